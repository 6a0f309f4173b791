/*
 * tiny_fmi3.h -- a small FMI 3.0 co-simulation implementation for the third-party test
 * FMUs (see tiny_fmi2.h for the model contract: m_reset, m_step, m_real -> Float64,
 * m_int -> Int32, m_bool -> Boolean). The FMI 3.0 functions a co-simulation host does not
 * need are generated as stubs returning fmi3Error (fmus/fmi3_stubs.py), so that a
 * host that resolves every symbol (FMPy) can load the library.
 *
 * With TINY_ME defined the FMU is a model-exchange FMU (no m_step): the model defines
 * NX, NZ, m_x, m_set_x, m_der, m_z and m_event as in tiny_fmi2.h.
 */
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

typedef struct {
    Model m;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    int terminated;
    double time;
} Instance;

static Instance *tiny_new(fmi3String token, fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
    if (strcmp(token, MODEL_GUID) != 0) return NULL;
    Instance *i = (Instance *)calloc(1, sizeof(Instance));
    i->env = env;
    i->log = log;
    m_reset(&i->m);
    return i;
}

#ifdef TINY_ME
fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
                                          fmi3Boolean logging, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback log) {
    (void)name, (void)res, (void)visible, (void)logging;
    return tiny_new(token, env, log);
}
fmi3Status fmi3EnterEventMode(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *needed, fmi3Boolean *term, fmi3Boolean *nominals,
                                    fmi3Boolean *values, fmi3Boolean *defined, fmi3Float64 *next) {
    *needed = false;
    *term = false;
    *nominals = false;
    *values = m_event(&((Instance *)c)->m, ((Instance *)c)->time) != 0;
    *defined = false;
    *next = 0;
    return fmi3OK;
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSet, fmi3Boolean *event, fmi3Boolean *term) {
    (void)c, (void)noSet;
    *event = false;
    *term = false;
    return fmi3OK;
}
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 t) { ((Instance *)c)->time = t; return fmi3OK; }
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t n) {
    if (n != NX) return fmi3Error;
    m_set_x(&((Instance *)c)->m, x);
    return fmi3OK;
}
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
    if (n != NX) return fmi3Error;
    m_x(&((Instance *)c)->m, x);
    return fmi3OK;
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t n) {
    if (n != NX) return fmi3Error;
    m_der(&((Instance *)c)->m, ((Instance *)c)->time, dx);
    return fmi3OK;
}
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t n) {
    if (n != NZ) return fmi3Error;
    if (n) m_z(&((Instance *)c)->m, ((Instance *)c)->time, z);
    return fmi3OK;
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
    (void)c;
    for (size_t k = 0; k < n; k++) x[k] = 1.0;
    return fmi3OK;
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { (void)c; *n = NZ; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { (void)c; *n = NX; return fmi3OK; }
#else
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
                                         fmi3Boolean logging, fmi3Boolean eventModeUsed, fmi3Boolean early,
                                         const fmi3ValueReference req[], size_t nreq,
                                         fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback upd) {
    (void)name, (void)res, (void)visible, (void)logging, (void)eventModeUsed, (void)early, (void)req, (void)nreq;
    (void)upd;
    return tiny_new(token, env, log);
}
#endif
void fmi3FreeInstance(fmi3Instance c) { free(c); }
const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cat[]) {
    (void)c, (void)on, (void)n, (void)cat;
    return fmi3OK;
}
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean td, fmi3Float64 tol, fmi3Float64 t0,
                                       fmi3Boolean sd, fmi3Float64 t1) {
    (void)c, (void)td, (void)tol, (void)t0, (void)sd, (void)t1;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) {
    m_reset(&((Instance *)c)->m);
    return fmi3OK;
}

#define GETSET3(NAME, CTYPE, ACC, FROM, TO)                                                                    \
    fmi3Status fmi3Get##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t n, CTYPE v[], size_t nv) {  \
        (void)nv;                                                                                             \
        for (size_t k = 0; k < n; k++) {                                                                      \
            void *p = ACC(&((Instance *)c)->m, vr[k]);                                                        \
            if (!p) return fmi3Error;                                                                         \
            v[k] = FROM;                                                                                      \
        }                                                                                                     \
        return fmi3OK;                                                                                        \
    }                                                                                                         \
    fmi3Status fmi3Set##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const CTYPE v[],         \
                             size_t nv) {                                                                     \
        (void)nv;                                                                                             \
        for (size_t k = 0; k < n; k++) {                                                                      \
            void *p = ACC(&((Instance *)c)->m, vr[k]);                                                        \
            if (!p) return fmi3Error;                                                                         \
            TO;                                                                                               \
        }                                                                                                     \
        return fmi3OK;                                                                                        \
    }
GETSET3(Float64, fmi3Float64, m_real, *(double *)p, *(double *)p = v[k])
GETSET3(Int32, fmi3Int32, m_int, *(int *)p, *(int *)p = v[k])
GETSET3(Boolean, fmi3Boolean, m_bool, *(int *)p != 0, *(int *)p = v[k] ? 1 : 0)

#ifndef TINY_ME
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSet, fmi3Boolean *event,
                      fmi3Boolean *terminate, fmi3Boolean *early, fmi3Float64 *last) {
    (void)noSet;
    Instance *i = (Instance *)c;
    int r = m_step(&i->m, t, h);
    *event = false;
    *early = false;
    *last = t + h;
    *terminate = r == 1;
    return r > 1 ? fmi3Error : fmi3OK;
}
#endif
