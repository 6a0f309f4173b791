/* limiter_core.c -- see limiter_core.h; each function names its Python twin. */
#include "limiter_core.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* limiter.max_safe_speed: scan for the first inadmissible speed, then bisect */
double limiter_max_safe_speed(double delta, const WsmParams *p, const WsmClass *cls, double llt_limit, double v_lo,
                              double v_hi, double bank) {
    const double scan = 0.5; /* limiter.SCAN */
    if (fabs(wsm_class_steady_state(v_lo, delta, p, cls, NULL, bank).llt) > llt_limit) return v_lo;
    double lo = v_lo, hi = -1.0, v = v_lo;
    while (v < v_hi) {
        v = fmin(v + scan, v_hi);
        if (fabs(wsm_class_steady_state(v, delta, p, cls, NULL, bank).llt) > llt_limit) {
            hi = v;
            break;
        }
        lo = v;
    }
    if (hi < 0) return v_hi;
    for (int i = 0; i < 30; i++) {
        double mid = 0.5 * (lo + hi);
        if (fabs(wsm_class_steady_state(mid, delta, p, cls, NULL, bank).llt) <= llt_limit)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

/* limiter.max_safe_steering */
double limiter_max_safe_steering(double v, const WsmParams *p, const WsmClass *cls, double llt_limit,
                                 double delta_hi, double bank) {
    if (fabs(wsm_class_steady_state(v, delta_hi, p, cls, NULL, bank).llt) <= llt_limit) return delta_hi;
    double lo = 0.0, hi = delta_hi;
    for (int i = 0; i < 30; i++) {
        double mid = 0.5 * (lo + hi);
        if (fabs(wsm_class_steady_state(v, mid, p, cls, NULL, bank).llt) <= llt_limit)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

static void append(char *message, int size, const char *what) {
    size_t used = strlen(message);
    if ((int)used < size - 1) snprintf(message + used, (size_t)size - used, "%s%s", used ? "; " : "", what);
}

/* LimiterParams.problems: the rules between parameters (each one's range: the FMU table's) */
int limiter_check(const LimiterParams *p, char *message, int size) {
    char buf[200];
    wsm_classes_check(p->n_classes, p->classes, message, size);
    if (!(p->steer_margin < p->llt_limit)) {
        snprintf(buf, sizeof(buf), "steer_margin = %g: must be in [0, llt_limit) (llt_limit = %g)", p->steer_margin,
                 p->llt_limit);
        append(message, size, buf);
    }
    if (!(p->v_search_max > p->min_speed)) {
        snprintf(buf, sizeof(buf), "v_search_max = %g, min_speed = %g: need v_search_max > min_speed > 0",
                 p->v_search_max, p->min_speed);
        append(message, size, buf);
    }
    return message[0] != '\0';
}

/* limiter.step */
/* limiter.oversteering */
static int oversteering(double v_measured, double yaw_rate, double delta_cmd, const LimiterParams *p) {
    if (!(p->oversteer_ratio > 0)) return 0;
    double r_kin = v_measured * tan(delta_cmd) / (p->vehicle.a + p->vehicle.b);
    return yaw_rate * r_kin >= 0 && fabs(yaw_rate) > p->oversteer_ratio * fabs(r_kin) + LIMITER_OVERSTEER_MARGIN;
}

LimiterOutputs limiter_step(LimiterState *s, double v_rider, double delta_rider, double v_measured, int selected,
                            double bank, double yaw_rate, double dt, const LimiterParams *p) {
    int k = selected < 0 ? 0 : selected > p->n_classes - 1 ? p->n_classes - 1 : selected;
    int higher = k - p->class_margin, lower = k + p->class_margin;
    const WsmClass *cls = &p->classes[higher < 0 ? 0 : higher];                     /* the larger LLT */
    const WsmClass *slip = &p->classes[lower > p->n_classes - 1 ? p->n_classes - 1 : lower]; /* less budget */
    double df = delta_rider, delta_dot = 0.0;
    if (s->started) indicator_filter(s->delta_filtered, delta_rider, dt, p->tau_derivative, &df, &delta_dot);
    /* the rider's steering rate is extrapolated for no longer than it has kept its sign */
    const IndicatorRate rate =
        indicator_rate_age(s->started, s->rate, s->delta_dot, delta_dot, dt, p->rate_floor, p->rate_hold);
    const double age = rate.age;
    double delta_h = indicator_steering_ahead(delta_rider, delta_dot, age, p->horizon);
    indicator_ground(&s->ground, s->started, bank, dt, p->tau_bank, p->tau_excitation, p->tau_rough);
    bank = s->ground.steady;                             /* the ground's steady bank, as the indicator's */
    const double adds = bank * delta_h > 0 ? bank : 0.0; /* a slope counts where it adds to the turn */
    /* what the ground's roll excitation can add is taken off the limit (the indicator's allowance) */
    const double limit = fmax(p->llt_limit - indicator_allowance(s->ground.roughness, p->excitation_gain), 0.0);
    double v_max = limiter_max_safe_speed(delta_h, &p->vehicle, cls, limit, p->min_speed, p->v_search_max, adds);
    const int active = v_max < v_rider;
    double v_ref, v_cmd;
    if (active) {
        double start = s->active ? s->v_ref : fmin(v_measured, v_rider);
        v_ref = v_max + exp(-3.0 * dt / p->closing_time) * (start - v_max);
        if (p->decel_fraction > 0) { /* within the driven axle's friction budget */
            double C, S;
            wsm_class_at(slip, 0.0, &C, &S);
            v_ref = fmax(v_ref, start - p->decel_fraction * 2.0 * C * S / p->vehicle.m_yaw * dt);
        }
        if (oversteering(v_measured, yaw_rate, s->delta_cmd, p)) v_ref = fmax(v_ref, v_measured); /* drag torque */
        v_cmd = fmin(v_rider, v_ref);
    } else {
        v_ref = v_cmd = v_rider;
    }
    double over = v_measured - v_cmd - p->brake_margin;
    double brake = over > 0 ? fmin(1.0, p->brake_gain * over) : 0.0;
    double correction = 0.0; /* reduction of |delta| [rad] */
    if (p->max_steering_correction > 0 && v_measured > v_max) {
        /* left turns only: a right turn on a bank b is the mirror image of a left turn on -b */
        double mirrored = fmax(copysign(1.0, delta_rider) * bank, 0.0); /* where it adds */
        double limit =
            limiter_max_safe_steering(v_measured, &p->vehicle, cls, p->llt_limit - p->steer_margin, 0.6, mirrored);
        correction = fmin(fmax(fabs(delta_rider) - limit, 0.0), p->max_steering_correction);
    }
    correction = fmin(correction, s->correction + LIMITER_APPLY_RATE * dt);   /* an actuator's rate */
    correction = fmax(correction, s->correction - LIMITER_RELEASE_RATE * dt); /* released gently */
    correction = fmin(correction, fabs(delta_rider));
    double delta_cmd = correction > 0 ? copysign(fabs(delta_rider) - correction, delta_rider) : delta_rider;
    /* intervening: the command differs from the rider's (limiter.step) */
    LimiterOutputs out = {v_cmd, brake, delta_cmd, v_max, v_cmd < v_rider || brake > 0.0 || delta_cmd != delta_rider};
    s->correction = correction;
    s->delta_cmd = delta_cmd;
    s->v_ref = v_ref;
    s->delta_filtered = df;
    s->active = active;
    s->started = 1;
    s->delta_dot = delta_dot;
    s->rate = rate;
    return out;
}
