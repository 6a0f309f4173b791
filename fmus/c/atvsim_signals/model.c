/*
 * model.c -- "atvsim_signals": time tables as FMU outputs, the input profiles of an
 * exported system (SSP) as a component any importer can run.
 *
 * Output k (value reference k) follows table k: SIGNALS_T/SIGNALS_V from
 * SIGNALS_START[k] to SIGNALS_START[k+1], linear or "previous" (piecewise constant)
 * interpolation, the first value before the first point and the last after the last.
 * The evaluation is the master's (cosim/manipulators.py, ProfileDriver.value): NumPy's
 * interp for linear tables, the last point at or before t + 1e-12 for "previous", so an
 * importer sampling the outputs at its communication points sees the values atvsim's
 * profiles would have set there.
 *
 * The tables are constants of signals_data.h, written for each export by
 * fmus/signals.py; the outputs at the end of each step are the tables at t + h.
 */
#include <math.h>

#include "atvsim_model.h"
#include "signals_data.h"

typedef struct {
    double y[SIGNALS_N];
} SignalsData;

const char ATV_MODEL_GUID[] = SIGNALS_GUID;

size_t model_size(void) { return sizeof(SignalsData); }

/* The last index i in [lo, hi) with T[i] <= t, or lo - 1 if there is none. */
static long last_at_or_before(long lo, long hi, double t) {
    long a = lo, b = hi; /* invariant: T[a-1] <= t < T[b] */
    while (a < b) {
        long mid = a + (b - a) / 2;
        if (SIGNALS_T[mid] <= t) a = mid + 1;
        else b = mid;
    }
    return a - 1;
}

static double value_at(unsigned k, double t) {
    const long lo = (long)SIGNALS_START[k], hi = (long)SIGNALS_START[k + 1];
    const double *T = SIGNALS_T, *V = SIGNALS_V;
    if (SIGNALS_PREVIOUS[k]) {
        long i = last_at_or_before(lo, hi, t + 1e-12);
        return V[i < lo ? lo : i];
    }
    if (!(t > T[lo])) return V[lo]; /* NumPy's interp: left value */
    if (!(t < T[hi - 1])) return V[hi - 1]; /* right value */
    {
        long j = last_at_or_before(lo, hi, t);
        double slope;
        if (T[j] == t) return V[j];
        slope = (V[j + 1] - V[j]) / (T[j + 1] - T[j]);
        return slope * (t - T[j]) + V[j];
    }
}

static void evaluate(SignalsData *m, double t) {
    unsigned k;
    for (k = 0; k < SIGNALS_N; k++) m->y[k] = value_at(k, t);
}

void model_reset(void *model) { evaluate((SignalsData *)model, 0.0); }

AtvStatus model_get_real(const void *model, fmi2ValueReference vr, fmi2Real *value) {
    if (vr >= SIGNALS_N) return ATV_UNKNOWN_VR;
    *value = ((const SignalsData *)model)->y[vr];
    return ATV_OK;
}

AtvStatus model_set_real(void *model, fmi2ValueReference vr, fmi2Real value, AtvPhase phase) {
    (void)model, (void)value, (void)phase;
    return vr < SIGNALS_N ? ATV_NOT_SETTABLE : ATV_UNKNOWN_VR; /* outputs only */
}

/* No Integer or Boolean variables: ../common/real_only.c. */

AtvStatus model_initialize(void *model, fmi2Real t0, const char **message) {
    (void)message;
    evaluate((SignalsData *)model, t0);
    return ATV_OK;
}

AtvStatus model_do_step(void *model, fmi2Real t, fmi2Real h, const char **message) {
    (void)message;
    evaluate((SignalsData *)model, t + h);
    return ATV_OK;
}
