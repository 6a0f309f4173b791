/* The Van der Pol oscillator as a model-exchange FMU: x0' = x1, x1' = mu (1 - x0^2) x1 - x0.
 * Real vr: 0 x0, 1 x1 (outputs, states), 2 mu (parameter), 3 der(x0), 4 der(x1). */
#define TINY_ME
#define NX 2
#define NZ 0
#define MODEL_GUID "{8c4e810f-3df3-4a00-8276-176fa3c9f0e1}"
typedef struct { double x0, x1, mu, d0, d1; } Model;
static void m_reset(Model *m) { m->x0 = 2.0; m->x1 = 0.0; m->mu = 1.0; m->d0 = m->d1 = 0; }
static void m_x(Model *m, double x[]) { x[0] = m->x0; x[1] = m->x1; }
static void m_set_x(Model *m, const double x[]) { m->x0 = x[0]; m->x1 = x[1]; }
static void m_der(Model *m, double t, double dx[]) {
    (void)t;
    dx[0] = m->d0 = m->x1;
    dx[1] = m->d1 = m->mu * (1.0 - m->x0 * m->x0) * m->x1 - m->x0;
}
static void m_z(Model *m, double t, double z[]) { (void)m, (void)t, (void)z; }
static int m_event(Model *m, double t) { (void)m, (void)t; return 0; }
static double *m_real(Model *m, unsigned vr) {
    return vr == 0 ? &m->x0 : vr == 1 ? &m->x1 : vr == 2 ? &m->mu : vr == 3 ? &m->d0 : vr == 4 ? &m->d1 : 0;
}
static int *m_int(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
static int *m_bool(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
static char *m_str(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
#include "tiny_fmi2.h"
