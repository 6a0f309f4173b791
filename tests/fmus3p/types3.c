/* FMI 3.0 types: Float64 y = 2u, Int32 n_out = n_in + steps, Boolean b_out = !b_in; a
 * Boolean 'done' requests termination (terminateSimulation) at step 'limit' (Int32). */
#define MODEL_GUID "{5e6f7a8b-9c0d-4e1f-a2b3-c4d5e6f7a803}"
typedef struct { double u, y; int n_in, n_out, steps, limit, b_in, b_out; } Model;
static void m_reset(Model *m) { m->u = m->y = 0; m->n_in = m->n_out = m->steps = 0; m->limit = 5; m->b_in = 0; m->b_out = 1; }
static int m_step(Model *m, double t, double h) {
    (void)t, (void)h;
    m->steps++;
    m->y = 2 * m->u;
    m->n_out = m->n_in + m->steps;
    m->b_out = !m->b_in;
    return m->steps >= m->limit ? 1 : 0;
}
static double *m_real(Model *m, unsigned vr) { return vr == 0 ? &m->u : vr == 1 ? &m->y : 0; }
static int *m_int(Model *m, unsigned vr) { return vr == 2 ? &m->n_in : vr == 3 ? &m->n_out : vr == 4 ? &m->limit : 0; }
static int *m_bool(Model *m, unsigned vr) { return vr == 5 ? &m->b_in : vr == 6 ? &m->b_out : 0; }
#include "tiny_fmi3.h"
