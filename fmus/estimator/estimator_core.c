/*
 * estimator_core.c -- the device's estimator, a line-by-line port of
 * controllers/estimator.py (see its docstring for the equations; docs/sensors.md for
 * their reasons). Every function here has its Python twin (wheel_speed, raw_speed,
 * rotate: _rotate, lever_arm: _lever_arm, suspension: _suspension, outputs: _outputs, still: _still,
 * turn_on: _turn_on, estimator_step: step, estimator_check: EstimatorParams.problems'
 * rule), with the same operations in the same order.
 */
#include "estimator_core.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

static double norm3(double x, double y, double z) { return sqrt(x * x + y * y + z * z); }

static double wheel_speed(const double *r, double yaw_rate, const EstimatorParams *p) {
    double front = p->wheel_radius_front * (0.5 * (r[6] + r[7]));
    double across = p->wheelbase * yaw_rate;
    double square = front * front - across * across;
    double carried = sqrt(square > 0.0 ? square : 0.0);
    front = front >= 0.0 ? carried : -carried;
    if (p->drive == 2) return front;
    double rear = p->wheel_radius_rear * (0.5 * (r[8] + r[9]));
    return fabs(front) <= fabs(rear) ? front : rear;
}

static double raw_speed(const double *r, double yaw_rate, const EstimatorParams *p) {
    double w = p->gnss_weight;
    return (1.0 - w) * wheel_speed(r, yaw_rate, p) + w * r[10];
}

/* u (a world-fixed vector in chassis axes) after the chassis turned at w for dt */
static void rotate(double *u, double wx, double wy, double wz, double dt) {
    double rate = norm3(wx, wy, wz);
    double angle = rate * dt;
    if (angle <= 0.0) return;
    double kx = wx / rate, ky = wy / rate, kz = wz / rate;
    double c = cos(angle), s = -sin(angle);
    double dot = kx * u[0] + ky * u[1] + kz * u[2];
    double cx = ky * u[2] - kz * u[1], cy = kz * u[0] - kx * u[2], cz = kx * u[1] - ky * u[0];
    double d = dot * (1.0 - c);
    double x = u[0] * c + cx * s + kx * d, y = u[1] * c + cy * s + ky * d, z = u[2] * c + cz * s + kz * d;
    u[0] = x;
    u[1] = y;
    u[2] = z;
}

/* the IMU's acceleration against the rear-axle centre's: dw/dt x r + w x (w x r) */
static void lever_arm(const double *w, const double *w_prev, double dt, const EstimatorParams *p, double *l) {
    double rx = p->imu_x, ry = p->imu_y, rz = p->imu_z;
    double dx = (w[0] - w_prev[0]) / dt, dy = (w[1] - w_prev[1]) / dt, dz = (w[2] - w_prev[2]) / dt;
    double cx = w[1] * rz - w[2] * ry, cy = w[2] * rx - w[0] * rz, cz = w[0] * ry - w[1] * rx;
    l[0] = (dy * rz - dz * ry) + (w[1] * cz - w[2] * cy);
    l[1] = (dz * rx - dx * rz) + (w[2] * cx - w[0] * cz);
    l[2] = (dx * ry - dy * rx) + (w[0] * cy - w[1] * cx);
}

/* the suspension's roll against the ground: s'' = w^2 (K accel_y - s) - 2 zeta w s' */
static void suspension(EstimatorState *s, double accel_y, double dt, const EstimatorParams *p) {
    double w = 2.0 * 3.14159265358979323846 * p->roll_frequency;
    int n = (int)ceil(w * dt / 0.2);
    if (n < 1) n = 1;
    double h = dt / (double)n;
    double target = p->roll_gradient * accel_y;
    double x = s->suspension, rate = s->suspension_rate;
    for (int i = 0; i < n; i++) {
        rate = rate + h * (w * w * (target - x) - 2.0 * p->roll_damping * w * rate);
        x = x + h * rate;
    }
    s->suspension = x;
    s->suspension_rate = rate;
}

static void outputs(const EstimatorState *s, double yaw_rate, const EstimatorParams *p, int stationary,
                    double *out, int *still_out) {
    double ux = s->up[0], uy = s->up[1], uz = s->up[2];
    double roll = atan2(uy, uz);
    double pitch = atan2(-ux, sqrt(uy * uy + uz * uz));
    out[0] = s->speed;
    out[1] = yaw_rate;
    out[2] = roll - s->suspension;
    out[3] = roll;
    out[4] = pitch;
    for (int i = 0; i < 3; i++) out[5 + i] = s->bias[i];
    *still_out = stationary;
}

static int still(const double *r, const double *bias, const double *accel, long long n_still,
                 const EstimatorParams *p) {
    for (int i = 6; i < 10; i++)
        if (!(fabs(r[i]) <= p->still_wheel)) return 0;
    for (int i = 0; i < 3; i++)
        if (!(fabs(r[i] - bias[i]) <= p->still_gyro)) return 0;
    if (n_still == 0) return 1;
    double dx = r[3] - accel[0], dy = r[4] - accel[1], dz = r[5] - accel[2];
    return norm3(dx, dy, dz) <= p->still_accel;
}

static void turn_on(EstimatorState *s, const double *r, double dt, const EstimatorParams *p, double *out,
                    int *still_out) {
    double fx = r[3], fy = r[4], fz = r[5];
    double n = norm3(fx, fy, fz);
    static const double zero[3] = {0.0, 0.0, 0.0};
    if (n > 0.5 * p->gravity) {
        s->up[0] = fx / n;
        s->up[1] = fy / n;
        s->up[2] = fz / n;
    } else {
        s->up[0] = 0.0;
        s->up[1] = 0.0;
        s->up[2] = 1.0;
    }
    int is_still = still(r, zero, zero, 0, p);
    for (int i = 0; i < 3; i++) s->mean[i] = is_still ? r[i] : 0.0;
    for (int i = 0; i < 3; i++) s->accel[i] = is_still ? r[3 + i] : 0.0;
    int stationary = is_still && dt >= p->still_time;
    for (int i = 0; i < 3; i++) s->bias[i] = stationary ? s->mean[i] : 0.0;
    for (int i = 0; i < 3; i++) s->rate[i] = r[i] - s->bias[i];
    s->started = 1;
    s->n_still = is_still ? 1 : 0;
    s->wheel = raw_speed(r, s->rate[2], p);
    s->speed = s->wheel;
    s->suspension = p->roll_gradient * fy;
    s->suspension_rate = 0.0;
    outputs(s, r[2] - s->bias[2], p, stationary, out, still_out);
}

int estimator_check(const EstimatorParams *p, char *message, int size) {
    message[0] = '\0';
    if (p->drive == 2 || p->drive == 4) return 0;
    snprintf(message, (size_t)size, "drive = %d: must be 2 (rear wheels driven) or 4 (all four)", p->drive);
    return 1;
}

void estimator_init(EstimatorState *s, double *out, int *stationary) {
    memset(s, 0, sizeof *s);
    s->up[2] = 1.0;
    for (int i = 0; i < ESTIMATOR_OUTPUTS; i++) out[i] = 0.0;
    *stationary = 0;
}

void estimator_step(EstimatorState *s, const EstimatorParams *p, const double *r, double dt, double *out,
                    int *still_out) {
    if (!s->started) {
        turn_on(s, r, dt, p, out, still_out);
        return;
    }
    /* at rest: the gyro's mean over the still period is its bias */
    if (still(r, s->bias, s->accel, s->n_still, p)) {
        s->n_still = s->n_still + 1;
        double gain = 1.0 / (double)s->n_still;
        if (dt / p->tau_bias > gain) gain = dt / p->tau_bias;
        for (int i = 0; i < 3; i++) s->mean[i] = s->mean[i] + gain * (r[i] - s->mean[i]);
        for (int i = 0; i < 3; i++) s->accel[i] = s->accel[i] + gain * (r[3 + i] - s->accel[i]);
    } else {
        s->n_still = 0;
    }
    int stationary = s->n_still > 0 && (double)s->n_still * dt >= p->still_time;
    if (stationary)
        for (int i = 0; i < 3; i++) s->bias[i] = s->mean[i];
    double w[3] = {r[0] - s->bias[0], r[1] - s->bias[1], r[2] - s->bias[2]};
    /* the pickups' speed, low-passed, and its rate of change (the low-pass' own derivative) */
    double raw = raw_speed(r, w[2], p);
    double wheel_dot = (raw - s->wheel) / (p->tau_wheel + dt);
    double wheel = s->wheel + dt * wheel_dot;
    double l[3] = {0.0, 0.0, 0.0};
    if (!stationary) lever_arm(w, s->rate, dt, p, l);
    /* the attitude: turned by the gyro, pulled toward the specific force less the IMU's own
     * acceleration (the rear axle's dv/dt + w x v, the lever arm's; none at rest) */
    double u[3] = {s->up[0], s->up[1], s->up[2]};
    rotate(u, w[0], w[1], w[2], dt);
    double v = s->speed;
    double a[3] = {0.0, 0.0, 0.0};
    if (!stationary) {
        a[0] = wheel_dot + l[0];
        a[1] = v * w[2] + l[1];
        a[2] = -v * w[1] + l[2];
    }
    double mx = r[3] - a[0], my = r[4] - a[1], mz = r[5] - a[2];
    double n = norm3(mx, my, mz);
    if (n > 0.0 && fabs(n - p->gravity) <= p->accel_gate) {
        double k = dt / (p->tau_roll + dt);
        u[0] = u[0] + k * (mx / n - u[0]);
        u[1] = u[1] + k * (my / n - u[1]);
        u[2] = u[2] + k * (mz / n - u[2]);
    }
    double nu = norm3(u[0], u[1], u[2]);
    for (int i = 0; i < 3; i++) s->up[i] = u[i] / nu;
    /* the speed: the rear axle's forward acceleration integrated, pulled to the pickups' */
    double forward = stationary ? 0.0 : r[3] - p->gravity * s->up[0] - l[0];
    double predicted = v + dt * forward;
    s->speed = predicted + dt / (p->tau_speed + dt) * (raw - predicted);
    s->wheel = wheel;
    suspension(s, r[4], dt, p);
    for (int i = 0; i < 3; i++) s->rate[i] = w[i];
    outputs(s, w[2], p, stationary, out, still_out);
}
