/* A ball falling under gravity and bouncing with restitution e: exact parabolas between
 * impacts, each impact located exactly inside doStep (a state event). Real vr: 0 h, 1 v
 * (outputs), 2 g, 3 e (parameters); Integer vr 0: bounces (output). */
#include <math.h>
#define MODEL_GUID "{1a5c2e44-0b9e-4c52-9d7e-3e5f6c7d8e90}"
typedef struct { double h, v, g, e; int bounces; } Model;
static void m_reset(Model *m) { m->h = 1.0; m->v = 0.0; m->g = 9.81; m->e = 0.7; m->bounces = 0; }
static int m_step(Model *m, double t, double h) {
    (void)t;
    double left = h;
    while (left > 0) {
        if (m->h <= 0 && fabs(m->v) < 1e-3) { m->h = 0; m->v = 0; return 0; } /* at rest */
        double impact = (m->v + sqrt(m->v * m->v + 2 * m->g * m->h)) / m->g; /* h(tau) = 0 */
        if (impact > left) {
            m->h += m->v * left - 0.5 * m->g * left * left;
            m->v -= m->g * left;
            return 0;
        }
        m->v = -m->e * (m->v - m->g * impact);
        m->h = 0;
        m->bounces++;
        left -= impact;
        if (impact <= 0 && fabs(m->v) < 1e-3) { m->v = 0; return 0; }
    }
    return 0;
}
static double *m_real(Model *m, unsigned vr) {
    return vr == 0 ? &m->h : vr == 1 ? &m->v : vr == 2 ? &m->g : vr == 3 ? &m->e : 0;
}
static int *m_int(Model *m, unsigned vr) { return vr == 0 ? &m->bounces : 0; }
static int *m_bool(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
static char *m_str(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
#include "tiny_fmi2.h"
