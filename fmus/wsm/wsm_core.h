/*
 * wsm_core.h -- the WSM model and the rollover-risk indicator, in C.
 *
 * A line-by-line port of controllers/wsm.py and controllers/indicator.py (the
 * Python reference): same equations, same solvers, same order of operations.
 * tests/data/wsm_vectors.json holds inputs and the Python outputs; both test
 * suites check them (tests/test_wsm_fmu.py). No FMI code here: fmus/wsm/model.c
 * maps FMI variables onto these functions, and the controller FMU reuses them.
 *
 * Conventions: ISO axes (x forward, y left, z up); r > 0 and delta > 0 in a left
 * turn; roll phi > 0 toward the right; side 1 = left, side 2 = right;
 * LLT = (Fn2 - Fn1)/(Fn2 + Fn1). SI units throughout.
 */
#ifndef ATVSIM_WSM_CORE_H
#define ATVSIM_WSM_CORE_H

#define WSM_G 9.81
#define WSM_PHI_MAX 1.5
#define WSM_MAX_CLASSES 8
#define WSM_MAX_LOAD 3 /* network points beyond LLT 0 per class (indicator.MAX_LOAD_POINTS) */

typedef struct {
    double m, I_x, I_y, I_z;   /* suspended mass [kg] and its inertias at G [kg m^2] */
    double m_yaw, I_z_yaw;     /* whole-vehicle mass [kg] and yaw inertia [kg m^2]    */
    double a, b, c;            /* O' to front/rear axle, track [m]                   */
    double h, k_r, b_r;        /* identified: O'-G [m], roll stiffness, damping       */
    double C, S;               /* tire: cornering stiffness [N/rad], threshold [rad]  */
    double u_min;              /* yaw frame held below this speed [m/s]              */
    double h_rc;               /* identified: roll centre O' above the ground [m]    */
    double phi_lift, k_lift;   /* identified: roll stiffness k_lift k_r beyond phi_lift [rad] */
} WsmParams;

typedef struct {
    double beta, yaw_rate, roll, a_y, llt;
    int converged;
} WsmSteady;

/* A ground class of the ground classes network (indicator.GroundClass): (C, S) at LLT 0,
 * then n_load further points (|LLT|, C, S), |LLT| ascending in (0, 1]; linear between
 * points, held beyond the last. Read at the NSM's steady LLT (wsm_nsm_steady_llt). */
typedef struct {
    double C, S;
    int n_load;
    double load_llt[WSM_MAX_LOAD], load_C[WSM_MAX_LOAD], load_S[WSM_MAX_LOAD];
} WsmClass;

typedef struct {
    WsmParams vehicle;
    int n_classes;
    WsmClass classes[WSM_MAX_CLASSES];
    double horizon, threshold, tau_derivative, tau_error, hysteresis, error_floor, dwell, rate_floor, rate_hold;
    int substeps;
    /* natural ground: the bank's low-pass [s], the excitation's high-pass [s], the
     * roughness's mean [s], the allowance per rad of the excitation's RMS [1/rad] */
    double tau_bank, tau_excitation, tau_rough, excitation_gain;
} IndicatorParams;

/* indicator.RateAge: the age of the steering rate */
typedef struct {
    double age;   /* how long the rate has kept its sign [s]                */
    double sign;  /* the sign of its last value above the floor (0: none)   */
    double quiet; /* how long it has been at or below the floor [s]         */
} IndicatorRate;

/* indicator.GroundFilter: the bank input's filters on natural ground [rad] */
typedef struct {
    double steady;    /* the ground's steady bank: the input's low-pass at tau_bank   */
    double fast;      /* the input's low-pass at tau_excitation                        */
    double fast2;     /* the low-pass at tau_excitation of the input's high-pass       */
    double roughness; /* the mean of the excitation's absolute value                  */
} IndicatorGround;

typedef struct {
    double yaw[WSM_MAX_CLASSES][2]; /* (beta, r) per class                       */
    double roll[2];                 /* (phi, phi_dot), driven by the selected class */
    WsmSteady steady;               /* the last prediction (warm start)          */
    int has_steady;
    double error[WSM_MAX_CLASSES];
    int selected;
    double since_change, v_filtered, delta_filtered;
    int started;
    double delta_dot; /* the last steering rate [rad/s] */
    IndicatorRate rate; /* how long it kept its sign (indicator_rate_age) */
    IndicatorGround ground; /* the bank input's filters (indicator_ground) */
} IndicatorState;

typedef struct {
    double llt, llt_predicted;
    int alarm, selected;
    double C, yaw_rate, beta, v_dot, delta_dot;
    double bank_steady, allowance; /* the steady bank the WSM takes [rad]; the alarm's allowance [1] */
} IndicatorOutputs;

/* WSM (controllers/wsm.py) */
double wsm_tire_force(double alpha, double C, double S);
double wsm_speed_at_roll_centre(double v, double beta, double r, double b);
/* u = {v, v_dot, delta, bank}: the ground's bank angle [rad], > 0 raises the left side */
void wsm_derivatives(const double x[4], const double u[4], const WsmParams *p, double xdot[4], double *a_y);
/* s: the lateral specific force at O' [m/s^2] (a_y + g sin(bank)) */
void wsm_normal_forces(double phi, double phi_dot, double phi_ddot, double r, double s, const WsmParams *p,
                       double bank, double *Fn1, double *Fn2);
double wsm_load_transfer(double Fn1, double Fn2);
double wsm_output_llt(const double x[4], const double u[4], const WsmParams *p);
void wsm_rk4_step(double x[4], const double u[4], double dt, const WsmParams *p, int substeps);
int wsm_substeps_for(double dt, double v, const WsmParams *p, int minimum);
void wsm_rk4_yaw(double *beta, double *r, const double u[4], double dt, const WsmParams *p, int substeps);
/* guess: a previous steady state at nearby inputs, or NULL; bank: the ground's bank angle [rad] */
WsmSteady wsm_steady_state(double v, double delta, const WsmParams *p, const WsmSteady *guess, double bank);
double wsm_nsm_steady_llt(double v, double delta, const WsmParams *p, double bank);

/* Ground classes (controllers/indicator.py) */
void wsm_class_at(const WsmClass *cls, double llt, double *C, double *S);
/* The vehicle's parameters with the class's (C, S) at the NSM load transfer llt. */
WsmParams wsm_class_params(const WsmParams *vehicle, const WsmClass *cls, double llt);
/* indicator.class_steady_state: the network read at the NSM's steady LLT at (v, delta). */
WsmSteady wsm_class_steady_state(double v, double delta, const WsmParams *vehicle, const WsmClass *cls,
                                 const WsmSteady *guess, double bank);

/* Indicator (controllers/indicator.py) */
/* The rules between parameters that one range cannot say; each parameter's own range is
 * the FMU table's (fmus/c/common/table_model.c table_check_parameters, run first). Returns
 * 0 when they hold; otherwise writes a message naming each broken one and what would be
 * valid. wsm_classes_check: the network's LLTs ascend from LLT 0 in each class used. */
int wsm_classes_check(int n_classes, const WsmClass classes[], char *message, int size);
int indicator_check(const IndicatorParams *p, char *message, int size);
void indicator_init(IndicatorState *s, const IndicatorParams *p);
/* The dirty-derivative filter s/(tau s + 1), backward Euler: new low-pass value and rate. */
void indicator_filter(double prev, double x, double dt, double tau, double *out, double *rate);
/* indicator._rate_age: how long the steering rate has kept its sign (also the controller's) */
IndicatorRate indicator_rate_age(int started, IndicatorRate last, double previous, double rate, double dt,
                                 double rate_floor, double rate_hold);
double indicator_steering_ahead(double delta, double rate, double age, double horizon);
/* indicator.ground_filter: the bank input's filters after a sample (also the controller's) */
void indicator_ground(IndicatorGround *g, int started, double bank, double dt, double tau_bank, double tau_excitation,
                      double tau_rough);
/* indicator.allowance: gain [1/rad] times the excitation's RMS, from its mean |.| roughness [rad] */
double indicator_allowance(double roughness, double gain);
IndicatorOutputs indicator_step(IndicatorState *s, double v, double delta, double yaw_rate, double bank, double dt,
                                const IndicatorParams *p);

#endif /* ATVSIM_WSM_CORE_H */
