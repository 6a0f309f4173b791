/*
 * model.c -- equations of "atvsim_bench_block", a first-order lag
 *
 *     dy/dt = (k*u - y) / T,        y(0) = y0
 *
 * integrated with one explicit Euler step per communication step h:
 *
 *     y(t+h) = y(t) + h * (k*u(t) - y(t)) / T
 *
 * The output y is the state: it does not depend on u at the same instant
 * (no direct feedthrough).  Explicit Euler is stable for h < 2*T.
 * Units: t, h, T in s; u, y in the same (arbitrary) unit; k dimensionless.
 *
 * The FMI plumbing is in ../common/fmi2_cs.c.
 */
#include <math.h>

#include "atvsim_model.h"

/* Value references: keep in sync with modelDescription.xml. */
enum { VR_U = 0, VR_Y = 1, VR_K = 2, VR_T = 3, VR_Y0 = 4 };

typedef struct {
    double u;  /* input                          */
    double y;  /* output = state                 */
    double k;  /* gain, fixed parameter          */
    double T;  /* time constant [s], fixed param */
    double y0; /* initial output, fixed param    */
} BlockData;

const char ATV_MODEL_GUID[] = "{6a1f0c3e-5b7d-4e21-9c4a-7f3b2d8e1a05}";

size_t model_size(void) { return sizeof(BlockData); }

void model_reset(void *model) {
    BlockData *m = (BlockData *)model;
    m->u = 1.0; /* an unconnected input sees a unit step at t = 0 */
    m->k = 1.0;
    m->T = 1.0;
    m->y0 = 0.0;
    m->y = m->y0;
}

AtvStatus model_get_real(const void *model, fmi2ValueReference vr, fmi2Real *value) {
    const BlockData *m = (const BlockData *)model;
    switch (vr) {
    case VR_U: *value = m->u; return ATV_OK;
    case VR_Y: *value = m->y; return ATV_OK;
    case VR_K: *value = m->k; return ATV_OK;
    case VR_T: *value = m->T; return ATV_OK;
    case VR_Y0: *value = m->y0; return ATV_OK;
    default: return ATV_UNKNOWN_VR;
    }
}

AtvStatus model_set_real(void *model, fmi2ValueReference vr, fmi2Real value, AtvPhase phase) {
    BlockData *m = (BlockData *)model;
    const int fixed_ok = phase != ATV_PHASE_STEPPING; /* fixed parameters */
    switch (vr) {
    case VR_U: m->u = value; return ATV_OK;
    case VR_Y: return ATV_NOT_SETTABLE; /* calculated output */
    case VR_K:
        if (!fixed_ok) return ATV_NOT_SETTABLE;
        m->k = value;
        return ATV_OK;
    case VR_T:
        if (!fixed_ok) return ATV_NOT_SETTABLE;
        if (!(value > 0.0)) return ATV_BAD_VALUE;
        m->T = value;
        return ATV_OK;
    case VR_Y0:
        if (!fixed_ok) return ATV_NOT_SETTABLE;
        m->y0 = value;
        m->y = value; /* y is calculated from y0 during initialization */
        return ATV_OK;
    default: return ATV_UNKNOWN_VR;
    }
}

/* No Integer or Boolean variables: ../common/real_only.c. */

AtvStatus model_initialize(void *model, fmi2Real t0, const char **message) {
    (void)t0;
    BlockData *m = (BlockData *)model;
    if (!(m->T > 0.0)) {
        *message = "time constant T must be > 0";
        return ATV_FAILED;
    }
    m->y = m->y0;
    return ATV_OK;
}

AtvStatus model_do_step(void *model, fmi2Real t, fmi2Real h, const char **message) {
    BlockData *m = (BlockData *)model;
    (void)t;
    m->y += h * (m->k * m->u - m->y) / m->T;
    if (!isfinite(m->y)) {
        *message = "output is not finite";
        return ATV_FAILED;
    }
    return ATV_OK;
}
