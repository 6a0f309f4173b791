/*
 * estimator_core.h -- the device's estimator (speed, yaw rate, attitude, the ground's bank,
 * the gyro's bias at rest from the sensor readings), a line-by-line port of
 * controllers/estimator.py, checked against tests/data/estimator_vectors.json.
 */
#ifndef ATVSIM_ESTIMATOR_CORE_H
#define ATVSIM_ESTIMATOR_CORE_H

#define ESTIMATOR_INPUTS 12  /* estimator.INPUTS */
#define ESTIMATOR_OUTPUTS 8  /* estimator.OUTPUTS but stationary, a Boolean */

/* estimator.EstimatorParams, in its order */
typedef struct {
    double wheel_radius_front, wheel_radius_rear; /* [m] */
    double wheelbase;                             /* L [m] */
    int drive;                                    /* 2: rear wheels driven; 4: all four */
    double roll_gradient;                         /* K [rad/(m/s2)] */
    double roll_frequency, roll_damping;          /* the roll mode [Hz], [1] */
    double gnss_weight;                           /* [1] */
    double tau_speed, tau_wheel, tau_roll;        /* [s] */
    double accel_gate;                            /* [m/s2] */
    double still_time;                            /* [s] */
    double still_wheel, still_gyro, still_accel;  /* [rad/s], [rad/s], [m/s2] */
    double tau_bias;                              /* [s] */
    double gravity;                               /* [m/s2] */
    double imu_x, imu_y, imu_z;                   /* [m] */
} EstimatorParams;

/* estimator.EstimatorState */
typedef struct {
    int started;
    long long n_still;
    double mean[3], accel[3], bias[3], up[3];
    double wheel, speed, suspension, suspension_rate;
    double rate[3];
} EstimatorState;

/* The rule a range cannot say (drive is 2 or 4); each parameter's range is the FMU
 * table's (table_check_parameters, run first). Returns 0 when it holds, else writes why. */
int estimator_check(const EstimatorParams *p, char *message, int size);
/* The estimator before its first step (estimator.initial_state): outputs 0. */
void estimator_init(EstimatorState *s, double *outputs, int *stationary);
/* One step of dt [s] with the readings at its end (estimator.step): writes the outputs. */
void estimator_step(EstimatorState *s, const EstimatorParams *p, const double *readings, double dt,
                    double *outputs, int *stationary);

#endif
