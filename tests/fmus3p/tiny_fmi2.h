/*
 * tiny_fmi2.h -- a small FMI 2.0 co-simulation implementation for the "third-party" test
 * FMUs of tests/test_third_party_fmus.py. It is written apart from atvsim's own plumbing
 * (fmus/c/common) on purpose: the master must run FMUs that atvsim did not write.
 *
 * The including model file defines MODEL_IDENTIFIER_STR, MODEL_GUID, the struct Model, and:
 *   static void m_reset(Model *m);
 *   static int m_step(Model *m, double t, double h);   0 ok, 1 terminate requested, 3 error
 *   static double *m_real(Model *m, unsigned vr);       NULL: unknown (likewise below)
 *   static int *m_int(Model *m, unsigned vr);
 *   static int *m_bool(Model *m, unsigned vr);
 *   static char *m_str(Model *m, unsigned vr);          a 64-byte buffer
 *
 * With TINY_ME defined the FMU is a model-exchange FMU instead (no m_step); the model
 * then defines NX states and NZ event indicators and:
 *   static void m_x(Model *m, double x[]);             the continuous states
 *   static void m_set_x(Model *m, const double x[]);
 *   static void m_der(Model *m, double t, double dx[]);
 *   static void m_z(Model *m, double t, double z[]);   event indicators
 *   static int m_event(Model *m, double t);            handle an event; 1: states changed
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    Model m;
    fmi2CallbackFunctions cb;
    fmi2String name;
    int terminated;
    double time;
} Instance;

static void say(Instance *i, fmi2Status s, const char *msg) {
    if (i->cb.logger) i->cb.logger(i->cb.componentEnvironment, i->name, s, "logAll", msg);
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    (void)res, (void)visible, (void)logging;
#ifdef TINY_ME
    if (type != fmi2ModelExchange || strcmp(guid, MODEL_GUID) != 0) return NULL;
#else
    if (type != fmi2CoSimulation || strcmp(guid, MODEL_GUID) != 0) return NULL;
#endif
    Instance *i = (Instance *)calloc(1, sizeof(Instance));
    i->cb = *cb;
    i->name = name;
    m_reset(&i->m);
    return i;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c, (void)on, (void)n, (void)cat;
    return fmi2OK;
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd,
                               fmi2Real t1) {
    (void)td, (void)tol, (void)sd, (void)t1;
    ((Instance *)c)->time = t0;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    m_reset(&((Instance *)c)->m);
    return fmi2OK;
}

#define GETSET(NAME, CTYPE, ACC, FROM, TO)                                                                    \
    fmi2Status fmi2Get##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t n, CTYPE v[]) {          \
        for (size_t k = 0; k < n; k++) {                                                                     \
            void *p = ACC(&((Instance *)c)->m, vr[k]);                                                       \
            if (!p) return fmi2Error;                                                                        \
            v[k] = FROM;                                                                                     \
        }                                                                                                    \
        return fmi2OK;                                                                                       \
    }                                                                                                        \
    fmi2Status fmi2Set##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t n, const CTYPE v[]) {    \
        for (size_t k = 0; k < n; k++) {                                                                     \
            void *p = ACC(&((Instance *)c)->m, vr[k]);                                                       \
            if (!p) return fmi2Error;                                                                        \
            TO;                                                                                              \
        }                                                                                                    \
        return fmi2OK;                                                                                       \
    }
GETSET(Real, fmi2Real, m_real, *(double *)p, *(double *)p = v[k])
GETSET(Integer, fmi2Integer, m_int, *(int *)p, *(int *)p = v[k])
GETSET(Boolean, fmi2Boolean, m_bool, *(int *)p, *(int *)p = v[k] != 0)
GETSET(String, fmi2String, m_str, (fmi2String)p, (strncpy((char *)p, v[k], 63), ((char *)p)[63] = 0))

#ifdef TINY_ME
fmi2Status fmi2EnterEventMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *e) {
    Instance *i = (Instance *)c;
    e->newDiscreteStatesNeeded = fmi2False;
    e->terminateSimulation = fmi2False;
    e->nominalsOfContinuousStatesChanged = fmi2False;
    e->valuesOfContinuousStatesChanged = m_event(&i->m, i->time) ? fmi2True : fmi2False;
    e->nextEventTimeDefined = fmi2False;
    e->nextEventTime = 0;
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSet, fmi2Boolean *event, fmi2Boolean *term) {
    (void)c, (void)noSet;
    *event = fmi2False;
    *term = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { ((Instance *)c)->time = t; return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t n) {
    if (n != NX) return fmi2Error;
    m_set_x(&((Instance *)c)->m, x);
    return fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    if (n != NX) return fmi2Error;
    m_x(&((Instance *)c)->m, x);
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t n) {
    if (n != NX) return fmi2Error;
    m_der(&((Instance *)c)->m, ((Instance *)c)->time, dx);
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t n) {
    if (n != NZ) return fmi2Error;
    if (n) m_z(&((Instance *)c)->m, ((Instance *)c)->time, z);
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t n) {
    (void)c;
    for (size_t k = 0; k < n; k++) x[k] = 1.0;
    return fmi2OK;
}
#else
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    (void)noSet;
    Instance *i = (Instance *)c;
    int r = m_step(&i->m, t, h);
    i->time = t + h;
    if (r == 1) {
        i->terminated = 1;
        say(i, fmi2OK, "terminate requested");
        return fmi2Discard;
    }
    if (r) {
        say(i, fmi2Error, "step failed");
        return fmi2Error;
    }
    return fmi2OK;
}
#endif
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    if (s != fmi2Terminated) return fmi2Discard;
    *v = ((Instance *)c)->terminated;
    return fmi2OK;
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    (void)c, (void)s, (void)v;
    return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = ((Instance *)c)->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {
    (void)c, (void)s, (void)v;
    return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {
    (void)c, (void)s, (void)v;
    return fmi2Discard;
}
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer o[], const fmi2Real v[]) {
    (void)c, (void)vr, (void)n, (void)o, (void)v;
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer o[], fmi2Real v[]) {
    (void)c, (void)vr, (void)n, (void)o, (void)v;
    return fmi2Error;
}
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c, (void)s; return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)c, (void)s; return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c, (void)s; return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    (void)c, (void)s, (void)n;
    return fmi2Error;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)c, (void)s, (void)b, (void)n;
    return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    (void)c, (void)b, (void)n, (void)s;
    return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[]) {
    (void)c, (void)u, (void)nu, (void)z, (void)nz, (void)dv, (void)dz;
    return fmi2Error;
}
