/* The bouncing ball of bouncingball_me.c as an FMI 3.0 model-exchange FMU. Float64 vr:
 * 0 h, 1 v, 2 g, 3 e, 4 der(h), 5 der(v), 7 the event indicator; Int32 vr 6: bounces. */
#define TINY_ME
#define NX 2
#define NZ 1
#define MODEL_GUID "{1a5c2e44-0b9e-4c52-9d7e-3e5f6c7d8e31}"
typedef struct { double h, v, g, e, dh, dv; int bounces, resting; } Model;
static void m_reset(Model *m) {
    m->h = 1.0; m->v = 0.0; m->g = 9.81; m->e = 0.7; m->dh = m->dv = 0; m->bounces = m->resting = 0;
}
static void m_x(Model *m, double x[]) { x[0] = m->h; x[1] = m->v; }
static void m_set_x(Model *m, const double x[]) { m->h = x[0]; m->v = x[1]; }
static void m_der(Model *m, double t, double dx[]) {
    (void)t;
    dx[0] = m->dh = m->resting ? 0.0 : m->v;
    dx[1] = m->dv = m->resting ? 0.0 : -m->g;
}
static void m_z(Model *m, double t, double z[]) { (void)t; z[0] = m->resting ? 1.0 : m->h; }
static int m_event(Model *m, double t) {
    (void)t;
    if (m->resting || m->h > 0 || m->v >= 0) return 0;
    m->h = 0.0;
    m->v = -m->e * m->v;
    m->bounces++;
    if (m->v < 0.1) m->v = 0.0, m->resting = 1;
    return 1;
}
static double *m_real(Model *m, unsigned vr) {
    return vr == 0 ? &m->h : vr == 1 ? &m->v : vr == 2 ? &m->g : vr == 3 ? &m->e : vr == 4 ? &m->dh
         : vr == 5 ? &m->dv : vr == 7 ? &m->h : 0; /* 7: the event indicator, h */
}
static int *m_int(Model *m, unsigned vr) { return vr == 6 ? &m->bounces : 0; }
static int *m_bool(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
#include "tiny_fmi3.h"
