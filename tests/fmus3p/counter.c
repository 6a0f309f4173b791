/* A counter that requests termination (Discard + fmi2Terminated) when it reaches its limit.
 * No inputs. Integer vr: 0 count (output), 1 limit (parameter). */
#define MODEL_GUID "{0d4bd1a9-6a7e-4f55-8e3f-2b1c0a9d8e7f}"
typedef struct { int count, limit; } Model;
static void m_reset(Model *m) { m->count = 0; m->limit = 7; }
static int m_step(Model *m, double t, double h) {
    (void)t, (void)h;
    m->count++;
    return m->count >= m->limit ? 1 : 0;
}
static double *m_real(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
static int *m_int(Model *m, unsigned vr) { return vr == 0 ? &m->count : vr == 1 ? &m->limit : 0; }
static int *m_bool(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
static char *m_str(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
#include "tiny_fmi2.h"
