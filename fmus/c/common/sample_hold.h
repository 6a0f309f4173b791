/*
 * sample_hold.h -- a device's own sample period under any communication step: the C
 * twin of controllers/sampling.py (its docstring states the semantics).
 *
 * Samples at t0 + n*T from an integer counter n (never an accumulated sum); sample n is
 * taken in the doStep [t, t + h) that contains its instant, with that step's inputs, and
 * its outputs are shown from t0 + (n + 1)*T on, held until the next sample's. The
 * sampler is plain old data, part of a model's data block, so FMU states copy it.
 *
 * Use, in a model's doStep from t by h:
 *     while (atv_sampler_due(&s, T, t + h)) {
 *         if (s.pending) out = pending;          shown at this sample's instant
 *         pending = step(inputs, T); atv_sampler_taken(&s);
 *     }
 *     if (atv_sampler_shown(&s, T, t + h)) { out = pending; s.pending = 0; }
 */
#ifndef ATVSIM_SAMPLE_HOLD_H
#define ATVSIM_SAMPLE_HOLD_H

/* controllers/sampling.py TOLERANCE: an instant within this many periods of a step's
 * end belongs to the next step */
#define ATV_SAMPLE_TOLERANCE 1e-9

typedef struct {
    double t0;      /* start time [s] (fmi2SetupExperiment's) */
    long long next; /* the next sample to take; its instant t0 + next*T */
    int pending;    /* the last sample's outputs wait to be shown at t0 + next*T */
} AtvSampler;

static inline void atv_sampler_start(AtvSampler *s, double t0) {
    s->t0 = t0;
    s->next = 0;
    s->pending = 0;
}

/* The instant [s] of the next sample (that of the pending outputs' showing). */
static inline double atv_sampler_instant(const AtvSampler *s, double period) {
    return s->t0 + (double)s->next * period;
}

/* Whether the next sample lies before the step's end t_end [s]. */
static inline int atv_sampler_due(const AtvSampler *s, double period, double t_end) {
    return atv_sampler_instant(s, period) < t_end - ATV_SAMPLE_TOLERANCE * period;
}

/* One sample taken: its outputs are pending until the next instant. */
static inline void atv_sampler_taken(AtvSampler *s) {
    s->next++;
    s->pending = 1;
}

/* Whether the pending outputs are shown at the step's end t_end [s]. */
static inline int atv_sampler_shown(const AtvSampler *s, double period, double t_end) {
    return s->pending && atv_sampler_instant(s, period) <= t_end + ATV_SAMPLE_TOLERANCE * period;
}

#endif /* ATVSIM_SAMPLE_HOLD_H */
