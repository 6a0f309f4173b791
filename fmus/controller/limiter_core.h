/*
 * limiter_core.h -- the corrective controller (speed limiter with a bounded steering
 * correction), a line-by-line port of controllers/limiter.py. It uses the WSM's
 * steady-state solve (fmus/wsm/wsm_core.c) rather than a copy of it.
 */
#ifndef ATVSIM_LIMITER_CORE_H
#define ATVSIM_LIMITER_CORE_H

#include "wsm_core.h"

typedef struct {
    WsmParams vehicle;
    int n_classes;
    WsmClass classes[WSM_MAX_CLASSES];
    double llt_limit, horizon, tau_derivative, closing_time, v_search_max, brake_margin, brake_gain, min_speed;
    double max_steering_correction, decel_fraction, oversteer_ratio, steer_margin, rate_floor, rate_hold;
    int class_margin;
    double tau_bank, tau_excitation, tau_rough, excitation_gain; /* natural ground: the indicator's */
} LimiterParams;

typedef struct {
    double v_ref, delta_filtered, correction, delta_cmd;
    int active, started;
    double delta_dot;   /* the last rate of the rider's steering [rad/s] */
    IndicatorRate rate; /* how long it kept its sign (indicator_rate_age) */
    IndicatorGround ground;     /* the bank input's filters (indicator_ground) */
} LimiterState;

#define LIMITER_RELEASE_RATE (2.0 * 3.14159265358979323846 / 180.0) /* limiter.RELEASE_RATE */
#define LIMITER_OVERSTEER_MARGIN 0.05 /* limiter.OVERSTEER_MARGIN */
#define LIMITER_APPLY_RATE 0.5                                     /* limiter.APPLY_RATE */

typedef struct {
    double v_cmd, brake, delta_cmd, v_max;
    int intervening;
} LimiterOutputs;

double limiter_max_safe_speed(double delta, const WsmParams *p, const WsmClass *cls, double llt_limit, double v_lo,
                              double v_hi, double bank);
double limiter_max_safe_steering(double v, const WsmParams *p, const WsmClass *cls, double llt_limit,
                                 double delta_hi, double bank);
/* The rules between parameters that one range cannot say (the classes' LLTs ascending,
 * steer_margin < llt_limit, v_search_max > min_speed); each parameter's own range is the
 * FMU table's (table_check_parameters, run first). Returns 0 when they hold; otherwise
 * writes a message naming every broken one. */
int limiter_check(const LimiterParams *p, char *message, int size);
/* bank: the ground's bank angle [rad], > 0 raises the left side */
LimiterOutputs limiter_step(LimiterState *s, double v_rider, double delta_rider, double v_measured, int selected,
                            double bank, double yaw_rate, double dt, const LimiterParams *p);

#endif
