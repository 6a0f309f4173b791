/* Every variable type: Real y = 2u + t, Integer n_out = n_in + steps, Boolean b_out = !b_in,
 * String s_out = s_param (a parameter). Real vr: 0 u (input), 1 y (output);
 * Integer vr: 0 n_in (input), 1 n_out (output); Boolean vr: 0 b_in, 1 b_out;
 * String vr: 0 s_param (parameter), 1 s_out (output). */
#include <string.h>
#define MODEL_GUID "{5e6f7a8b-9c0d-4e1f-a2b3-c4d5e6f7a8b9}"
typedef struct { double u, y; int n_in, n_out, steps, b_in, b_out; char s_param[64], s_out[64]; } Model;
static void m_reset(Model *m) {
    memset(m, 0, sizeof(*m));
    strcpy(m->s_param, "hello");
    strcpy(m->s_out, "hello");
    m->b_out = 1;
}
static int m_step(Model *m, double t, double h) {
    m->steps++;
    m->y = 2 * m->u + t + h;
    m->n_out = m->n_in + m->steps;
    m->b_out = !m->b_in;
    strcpy(m->s_out, m->s_param);
    return 0;
}
static double *m_real(Model *m, unsigned vr) { return vr == 0 ? &m->u : vr == 1 ? &m->y : 0; }
static int *m_int(Model *m, unsigned vr) { return vr == 0 ? &m->n_in : vr == 1 ? &m->n_out : 0; }
static int *m_bool(Model *m, unsigned vr) { return vr == 0 ? &m->b_in : vr == 1 ? &m->b_out : 0; }
static char *m_str(Model *m, unsigned vr) { return vr == 0 ? m->s_param : vr == 1 ? m->s_out : 0; }
#include "tiny_fmi2.h"
