/*
 * pythonfmu_shim.c -- an FMI 2.0 co-simulation layer in front of pythonfmu's binary, so
 * that a pythonfmu FMU says why it failed to a master that turned debug logging off.
 *
 * pythonfmu 0.7.0's C++ logger drops every message, of any status, while loggingOn is
 * false (PyLogger::log), and any Python exception becomes Fatal: a plain FMPy call then
 * only reads "fmi2DoStep failed with status 4 (fatal)". This library is the FMU's
 * binaries/<platform>/<id>.so; pythonfmu's own library is renamed beside it to
 * <id>_pythonfmu.so (fmus/build.py). It dlopen()s that library from its own folder
 * (dladdr on one of its symbols gives the path) and forwards every fmi2 function of the
 * co-simulation API, with two differences:
 *
 *  - fmi2Instantiate gives the inner library callbacks of its own, and loggingOn = true
 *    (then fmi2SetDebugLogging(true, all categories)), so every message reaches the shim;
 *    the shim's logger passes a message to the master's logger, with the master's
 *    componentEnvironment, if its status is Warning, Discard, Error or Fatal (always), or
 *    if the master asked for it: its loggingOn / fmi2SetDebugLogging, with pythonfmu's rule
 *    (on, and no categories or the message's among them). A message reaches the master
 *    exactly as pythonfmu passes it: the same instance name, category and text (not
 *    formatted again; pythonfmu never passes arguments for the text).
 *  - fmi2SetDebugLogging is not forwarded: the shim keeps the master's choice and the
 *    inner instance stays at "everything".
 *
 * Statuses are returned unchanged (a Fatal stays Fatal: after a Python exception the
 * shim cannot tell whether the instance is still usable), and FMU states are the inner
 * library's, passed through. An fmi2Component of the shim wraps the inner's.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define INNER_SUFFIX "_pythonfmu.so"
#define PATH_BUF 4096

/* The inner library's functions, looked up once per process. */
static struct {
    void *handle;
    char error[PATH_BUF + 256]; /* room for a path of PATH_BUF bytes */
    fmi2GetTypesPlatformTYPE *GetTypesPlatform;
    fmi2GetVersionTYPE *GetVersion;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2GetRealOutputDerivativesTYPE *GetRealOutputDerivatives;
    fmi2DoStepTYPE *DoStep;
    fmi2CancelStepTYPE *CancelStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
} inner;

static pthread_once_t inner_once = PTHREAD_ONCE_INIT;

/* The symbol `name` of the inner library into *slot; false (and inner.error) if absent. */
static int lookup(void **slot, const char *name) {
    *slot = dlsym(inner.handle, name);
    if (*slot == NULL) {
        snprintf(inner.error, sizeof inner.error, "pythonfmu shim: %s not found in the inner library", name);
        return 0;
    }
    return 1;
}

#define LOOKUP(field) ok = ok && lookup((void **)&inner.field, "fmi2" #field)

static void load_inner(void) {
    Dl_info info;
    char path[PATH_BUF];
    if (dladdr((void *)&load_inner, &info) == 0 || info.dli_fname == NULL) {
        snprintf(inner.error, sizeof inner.error, "pythonfmu shim: dladdr cannot locate the shim library");
        return;
    }
    /* <folder>/<id>.so -> <folder>/<id>_pythonfmu.so */
    size_t len = strlen(info.dli_fname);
    const char *dot = strrchr(info.dli_fname, '.');
    const char *slash = strrchr(info.dli_fname, '/');
    size_t stem = (dot != NULL && (slash == NULL || dot > slash)) ? (size_t)(dot - info.dli_fname) : len;
    if (stem + sizeof INNER_SUFFIX > sizeof path) {
        snprintf(inner.error, sizeof inner.error, "pythonfmu shim: path too long: %s", info.dli_fname);
        return;
    }
    memcpy(path, info.dli_fname, stem);
    memcpy(path + stem, INNER_SUFFIX, sizeof INNER_SUFFIX);
    inner.handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (inner.handle == NULL) {
        const char *why = dlerror();
        /* dlerror's text names the file */
        snprintf(inner.error, sizeof inner.error, "pythonfmu shim: cannot load the inner library: %s",
                 why ? why : path);
        return;
    }
    int ok = 1;
    LOOKUP(GetTypesPlatform);
    LOOKUP(GetVersion);
    LOOKUP(SetDebugLogging);
    LOOKUP(Instantiate);
    LOOKUP(FreeInstance);
    LOOKUP(SetupExperiment);
    LOOKUP(EnterInitializationMode);
    LOOKUP(ExitInitializationMode);
    LOOKUP(Terminate);
    LOOKUP(Reset);
    LOOKUP(GetReal);
    LOOKUP(GetInteger);
    LOOKUP(GetBoolean);
    LOOKUP(GetString);
    LOOKUP(SetReal);
    LOOKUP(SetInteger);
    LOOKUP(SetBoolean);
    LOOKUP(SetString);
    LOOKUP(GetFMUstate);
    LOOKUP(SetFMUstate);
    LOOKUP(FreeFMUstate);
    LOOKUP(SerializedFMUstateSize);
    LOOKUP(SerializeFMUstate);
    LOOKUP(DeSerializeFMUstate);
    LOOKUP(GetDirectionalDerivative);
    LOOKUP(SetRealInputDerivatives);
    LOOKUP(GetRealOutputDerivatives);
    LOOKUP(DoStep);
    LOOKUP(CancelStep);
    LOOKUP(GetStatus);
    LOOKUP(GetRealStatus);
    LOOKUP(GetIntegerStatus);
    LOOKUP(GetBooleanStatus);
    LOOKUP(GetStringStatus);
    if (!ok) {
        dlclose(inner.handle);
        inner.handle = NULL;
    }
}

/* Whether the inner library is loaded (it is loaded on the first call). */
static int have_inner(void) {
    pthread_once(&inner_once, load_inner);
    return inner.handle != NULL;
}

__attribute__((destructor)) static void unload_inner(void) {
    if (inner.handle != NULL) {
        dlclose(inner.handle);
        inner.handle = NULL;
    }
}

/* One instance: the inner's, and what the master gave and asked. */
typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions master;  /* the master's callbacks, as given */
    fmi2CallbackFunctions wrapped; /* the inner's: the shim's logger, this as environment */
    int loggingOn;                 /* what the master asked (fmi2Instantiate, fmi2SetDebugLogging) */
    size_t nCategories;            /* 0: all categories */
    char **categories;
} Shim;

static int asked_for(const Shim *s, fmi2String category) {
    if (!s->loggingOn) return 0;
    if (s->nCategories == 0) return 1;
    const char *cat = category ? category : ""; /* pythonfmu passes NULL for "" */
    for (size_t i = 0; i < s->nCategories; i++)
        if (strcmp(s->categories[i], cat) == 0) return 1;
    return 0;
}

/* The inner's logger: pass the message on if it is not OK (a warning, a discard, an
 * error), or if the master asked for it. pythonfmu never passes arguments for the
 * message, so the message is passed on as it came (the same pointer, as format). */
static void shim_logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    const Shim *s = (const Shim *)env;
    if (s == NULL || s->master.logger == NULL) return;
    int always = status == fmi2Warning || status == fmi2Discard || status == fmi2Error || status == fmi2Fatal;
    if (always || asked_for(s, category))
        s->master.logger(s->master.componentEnvironment, instanceName, status, category, message);
}

static void shim_step_finished(fmi2ComponentEnvironment env, fmi2Status status) {
    const Shim *s = (const Shim *)env;
    if (s != NULL && s->master.stepFinished != NULL) s->master.stepFinished(s->master.componentEnvironment, status);
}

static void free_categories(Shim *s) {
    for (size_t i = 0; i < s->nCategories; i++) free(s->categories[i]);
    free(s->categories);
    s->categories = NULL;
    s->nCategories = 0;
}

/* ---- common functions ------------------------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return have_inner() ? inner.GetTypesPlatform() : fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return have_inner() ? inner.GetVersion() : fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    if (functions == NULL) return NULL;
    if (!have_inner()) {
        if (functions->logger != NULL)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Fatal, "logStatusFatal", "%s",
                              inner.error);
        return NULL;
    }
    Shim *s = calloc(1, sizeof *s);
    if (s == NULL) {
        if (functions->logger != NULL)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Fatal, "logStatusFatal",
                              "pythonfmu shim: out of memory");
        return NULL;
    }
    s->master = *functions;
    s->wrapped = *functions;
    s->wrapped.logger = shim_logger;
    s->wrapped.stepFinished = functions->stepFinished ? shim_step_finished : NULL;
    s->wrapped.componentEnvironment = s;
    s->loggingOn = loggingOn == fmi2True;
    /* pythonfmu keeps a pointer to the callbacks: s->wrapped lives as long as the instance */
    s->inner = inner.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &s->wrapped, visible, fmi2True);
    if (s->inner == NULL) {
        free(s);
        return NULL;
    }
    inner.SetDebugLogging(s->inner, fmi2True, 0, NULL);
    return s;
}

void fmi2FreeInstance(fmi2Component c) {
    Shim *s = (Shim *)c;
    if (s == NULL) return;
    inner.FreeInstance(s->inner); /* it may still log: s stays valid until it returns */
    free_categories(s);
    free(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Shim *s = (Shim *)c;
    if (s == NULL) return fmi2Error;
    char **copy = NULL;
    if (nCategories > 0) {
        if (categories == NULL) return fmi2Error;
        copy = calloc(nCategories, sizeof *copy);
        if (copy == NULL) return fmi2Error;
        for (size_t i = 0; i < nCategories; i++) {
            copy[i] = strdup(categories[i] ? categories[i] : "");
            if (copy[i] == NULL) {
                for (size_t j = 0; j < i; j++) free(copy[j]);
                free(copy);
                return fmi2Error;
            }
        }
    }
    free_categories(s);
    s->loggingOn = loggingOn == fmi2True;
    s->categories = copy;
    s->nCategories = nCategories;
    return fmi2OK;
}

#define INNER(c) (((Shim *)(c))->inner)
#define GUARD(c) \
    if ((c) == NULL) return fmi2Error

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    GUARD(c);
    return inner.SetupExperiment(INNER(c), toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    GUARD(c);
    return inner.EnterInitializationMode(INNER(c));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    GUARD(c);
    return inner.ExitInitializationMode(INNER(c));
}

fmi2Status fmi2Terminate(fmi2Component c) {
    GUARD(c);
    return inner.Terminate(INNER(c));
}

fmi2Status fmi2Reset(fmi2Component c) {
    GUARD(c);
    return inner.Reset(INNER(c));
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    GUARD(c);
    return inner.GetReal(INNER(c), vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    GUARD(c);
    return inner.GetInteger(INNER(c), vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    GUARD(c);
    return inner.GetBoolean(INNER(c), vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    GUARD(c);
    return inner.GetString(INNER(c), vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    GUARD(c);
    return inner.SetReal(INNER(c), vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    GUARD(c);
    return inner.SetInteger(INNER(c), vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    GUARD(c);
    return inner.SetBoolean(INNER(c), vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    GUARD(c);
    return inner.SetString(INNER(c), vr, nvr, value);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    GUARD(c);
    return inner.GetFMUstate(INNER(c), FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    GUARD(c);
    return inner.SetFMUstate(INNER(c), FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    GUARD(c);
    return inner.FreeFMUstate(INNER(c), FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    GUARD(c);
    return inner.SerializedFMUstateSize(INNER(c), FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    GUARD(c);
    return inner.SerializeFMUstate(INNER(c), FMUstate, serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    GUARD(c);
    return inner.DeSerializeFMUstate(INNER(c), serializedState, size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    GUARD(c);
    return inner.GetDirectionalDerivative(INNER(c), vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown);
}

/* ---- co-simulation functions ----------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    GUARD(c);
    return inner.SetRealInputDerivatives(INNER(c), vr, nvr, order, value);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    GUARD(c);
    return inner.GetRealOutputDerivatives(INNER(c), vr, nvr, order, value);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    GUARD(c);
    return inner.DoStep(INNER(c), currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    GUARD(c);
    return inner.CancelStep(INNER(c));
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    GUARD(c);
    return inner.GetStatus(INNER(c), s, value);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    GUARD(c);
    return inner.GetRealStatus(INNER(c), s, value);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    GUARD(c);
    return inner.GetIntegerStatus(INNER(c), s, value);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    GUARD(c);
    return inner.GetBooleanStatus(INNER(c), s, value);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    GUARD(c);
    return inner.GetStringStatus(INNER(c), s, value);
}
