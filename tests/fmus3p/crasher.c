/* An FMU that ends its process, as a careless third-party FMU may: after `after` steps,
 * fmi2DoStep calls exit(0) (mode 0), exit(7) (mode 7), abort() (mode 1) or writes through
 * a null pointer (mode 2, a segmentation fault). Built with -DEXIT_IN_INSTANTIATE, it
 * calls exit(0) inside fmi2Instantiate instead.
 * Real vr: 0 y = t at the step's end (output). Integer vr: 0 mode, 1 after (parameters). */
#include <stdio.h>
#include <stdlib.h>

#define MODEL_GUID "{7a8b9c0d-1e2f-4a3b-c4d5-e6f7a8b9c0d1}"
typedef struct { double y; int mode, after, steps; } Model;
static void m_reset(Model *m) {
#ifdef EXIT_IN_INSTANTIATE
    exit(0);
#endif
    m->y = 0.0, m->mode = 0, m->after = 29, m->steps = 0;
}
static int m_step(Model *m, double t, double h) {
    if (m->steps++ >= m->after) {
        fflush(stdout);
        switch (m->mode) {
        case 1: abort();
        case 2: *(volatile int *)0 = 1; break;
        default: exit(m->mode);
        }
    }
    m->y = t + h;
    return 0;
}
static double *m_real(Model *m, unsigned vr) { return vr == 0 ? &m->y : 0; }
static int *m_int(Model *m, unsigned vr) { return vr == 0 ? &m->mode : vr == 1 ? &m->after : 0; }
static int *m_bool(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
static char *m_str(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
#include "tiny_fmi2.h"
