/* An FMU with an input and no outputs (a data logger): it only accumulates its input.
 * Real vr: 0 u (input), 1 total (local). */
#define MODEL_GUID "{6f7a8b9c-0d1e-4f2a-b3c4-d5e6f7a8b9c0}"
typedef struct { double u, total; } Model;
static void m_reset(Model *m) { m->u = 0; m->total = 0; }
static int m_step(Model *m, double t, double h) { (void)t; m->total += m->u * h; return 0; }
static double *m_real(Model *m, unsigned vr) { return vr == 0 ? &m->u : vr == 1 ? &m->total : 0; }
static int *m_int(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
static int *m_bool(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
static char *m_str(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
#include "tiny_fmi2.h"
