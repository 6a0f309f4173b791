/*
 * wsm_core.c -- see wsm_core.h. Each function names its Python twin.
 */
#include "wsm_core.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define INDICATOR_SQRT_HALF_PI 1.2533141373155003 /* indicator.SQRT_HALF_PI */
#define INDICATOR_ROUGH_CLIP 3.0                  /* indicator.ROUGH_CLIP */
#define INDICATOR_ROUGH_FLOOR 1e-3                /* indicator.ROUGH_FLOOR [rad] */

/* wsm.tire_force */
double wsm_tire_force(double alpha, double C, double S) {
    double mag = fmin(C * fabs(alpha), C * S);
    if (alpha > 0) return -mag;
    if (alpha < 0) return mag;
    return 0.0;
}

/* wsm.speed_at_roll_centre */
double wsm_speed_at_roll_centre(double v, double beta, double r, double b) {
    if (v <= 0.0) return v;
    double cb = cos(beta);
    double alpha_r = atan((v * sin(beta) - b * r) / (v * cb));
    return v * cos(alpha_r) / cb;
}

/* wsm.specific_force: a_y less gravity's component along y on ground banked by bank */
static double specific_force(double a_y, double bank) { return bank != 0.0 ? a_y + WSM_G * sin(bank) : a_y; }

/* wsm.yaw_frame (with wsm.slip_angles) */
static void yaw_frame(double beta, double r, double U, double delta, const WsmParams *p, double bank,
                      double *beta_dot, double *r_dot) {
    double vx = U * cos(beta), vy = U * sin(beta);
    double alpha_f = atan((vy + p->a * r) / vx) - delta;
    double alpha_r = atan((vy - p->b * r) / vx);
    double L = p->a + p->b;
    double F_f = wsm_tire_force(alpha_f, p->C * 2.0 * p->b / L, p->S); /* C shared by static axle loads */
    double F_r = wsm_tire_force(alpha_r, p->C * 2.0 * p->a / L, p->S);
    *beta_dot = (F_f * cos(delta - beta) + F_r * cos(beta)) / (p->m_yaw * U) - r;
    if (bank != 0.0) *beta_dot -= WSM_G * sin(bank) * cos(beta) / U;
    *r_dot = (p->a * F_f * cos(delta) - p->b * F_r) / p->I_z_yaw;
}

/* wsm.roll_torque: k_r phi up to phi_lift, then the slope k_lift k_r */
static double roll_torque(double phi, const WsmParams *p) {
    const double x = fabs(phi);
    if (x <= p->phi_lift) return p->k_r * phi;
    return copysign(p->k_r * (p->phi_lift + p->k_lift * (x - p->phi_lift)), phi);
}

/* wsm.roll_stiffness */
static double roll_stiffness(double phi, const WsmParams *p) {
    return fabs(phi) < p->phi_lift ? p->k_r : p->k_lift * p->k_r;
}

/* wsm.roll_acceleration (eq. 8) */
static double roll_acceleration(double phi, double phi_dot, double r, double a_y, const WsmParams *p) {
    double restoring = (roll_torque(phi, p) + p->b_r * phi_dot) / (p->m * p->h);
    double num = p->h * phi_dot * phi_dot * sin(phi) + p->h * r * r * sin(phi) + a_y - restoring * cos(phi);
    return num / (p->h * cos(phi));
}

/* wsm.normal_forces (eqs. 9, 10, with the roll centre at h_rc above the ground) */
void wsm_normal_forces(double phi, double phi_dot, double phi_ddot, double r, double s, const WsmParams *p,
                       double bank, double *Fn1, double *Fn2) {
    double restoring = (roll_torque(phi, p) + p->b_r * phi_dot) / (p->m * p->h);
    double g_n = bank != 0.0 ? WSM_G * cos(bank) : WSM_G;
    double total =
        p->m * (-p->h * phi_ddot * sin(phi) - p->h * phi_dot * phi_dot * cos(phi) + g_n - restoring * sin(phi));
    double lateral = p->m * (s - p->h * phi_ddot * cos(phi) + p->h * phi_dot * phi_dot * sin(phi));
    double diff = (2.0 / p->c) * (p->I_x * phi_ddot + (p->I_z - p->I_y) * r * r * cos(phi) * sin(phi) -
                                  p->h * sin(phi) * total - p->h_rc * lateral);
    *Fn1 = 0.5 * (total + diff);
    *Fn2 = 0.5 * (total - diff);
}

/* wsm.load_transfer */
double wsm_load_transfer(double Fn1, double Fn2) {
    double total = Fn1 + Fn2;
    if (total <= 0) return Fn2 == Fn1 ? 0.0 : copysign(1.0, Fn2 - Fn1); /* past tipping */
    return fmax(-1.0, fmin(1.0, (Fn2 - Fn1) / total));
}

/* wsm.roll_load_transfer: past tipping, +-1 with the sign of phi (the side it rolls to) */
static double roll_load_transfer(double phi, double Fn1, double Fn2) {
    if (fabs(phi) >= WSM_PHI_MAX || Fn1 + Fn2 <= 0.0) return phi == 0.0 ? 0.0 : copysign(1.0, phi);
    return wsm_load_transfer(Fn1, Fn2);
}

/* wsm.yaw_derivatives */
static void yaw_derivatives(double beta, double r, double v, double v_dot, double delta, double bank,
                            const WsmParams *p, double *beta_dot, double *r_dot, double *a_y) {
    *beta_dot = *r_dot = *a_y = 0.0;
    if (v < p->u_min) return;
    double U = wsm_speed_at_roll_centre(v, beta, r, p->b);
    yaw_frame(beta, r, U, delta, p, bank, beta_dot, r_dot);
    *a_y = v_dot * sin(beta) + U * (*beta_dot + r) * cos(beta);
}

/* wsm.derivatives */
void wsm_derivatives(const double x[4], const double u[4], const WsmParams *p, double xdot[4], double *a_y) {
    double beta = x[0], r = x[1], phi = x[2], phi_dot = x[3];
    double beta_dot, r_dot;
    yaw_derivatives(beta, r, u[0], u[1], u[2], u[3], p, &beta_dot, &r_dot, a_y);
    double phi_ddot = roll_acceleration(phi, phi_dot, r, specific_force(*a_y, u[3]), p);
    if (fabs(phi) >= WSM_PHI_MAX && phi * phi_dot >= 0 && phi * phi_ddot > 0) {
        phi_dot = 0.0;
        phi_ddot = 0.0;
    }
    xdot[0] = beta_dot;
    xdot[1] = r_dot;
    xdot[2] = phi_dot;
    xdot[3] = phi_ddot;
}

/* wsm.outputs, its LLT */
double wsm_output_llt(const double x[4], const double u[4], const WsmParams *p) {
    double xdot[4], a_y, Fn1, Fn2;
    wsm_derivatives(x, u, p, xdot, &a_y);
    wsm_normal_forces(x[2], x[3], xdot[3], x[1], specific_force(a_y, u[3]), p, u[3], &Fn1, &Fn2);
    return roll_load_transfer(x[2], Fn1, Fn2);
}

/* wsm.rk4_step */
void wsm_rk4_step(double x[4], const double u[4], double dt, const WsmParams *p, int substeps) {
    double h = dt / substeps, k1[4], k2[4], k3[4], k4[4], tmp[4], a_y;
    for (int s = 0; s < substeps; s++) {
        wsm_derivatives(x, u, p, k1, &a_y);
        for (int i = 0; i < 4; i++) tmp[i] = x[i] + h / 2 * k1[i];
        wsm_derivatives(tmp, u, p, k2, &a_y);
        for (int i = 0; i < 4; i++) tmp[i] = x[i] + h / 2 * k2[i];
        wsm_derivatives(tmp, u, p, k3, &a_y);
        for (int i = 0; i < 4; i++) tmp[i] = x[i] + h * k3[i];
        wsm_derivatives(tmp, u, p, k4, &a_y);
        for (int i = 0; i < 4; i++) x[i] = x[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
        if (fabs(x[2]) >= WSM_PHI_MAX) {
            x[2] = copysign(WSM_PHI_MAX, x[2]);
            if (x[2] * x[3] > 0) x[3] = 0.0;
        }
    }
}

/* wsm.substeps_for */
int wsm_substeps_for(double dt, double v, const WsmParams *p, int minimum) {
    if (v < p->u_min) return minimum;
    double L = p->a + p->b, C_f = p->C * 2.0 * p->b / L, C_r = p->C * 2.0 * p->a / L;
    double rate = (C_f + C_r) / (p->m_yaw * v) + (p->a * p->a * C_f + p->b * p->b * C_r) / (p->I_z_yaw * v);
    int n = (int)ceil(dt * rate / 2.0);
    return n > minimum ? n : minimum;
}

/* wsm.rk4_yaw */
void wsm_rk4_yaw(double *beta, double *r, const double u[4], double dt, const WsmParams *p, int substeps) {
    double h = dt / substeps, b = *beta, y = *r, a;
    double k1b, k1r, k2b, k2r, k3b, k3r, k4b, k4r;
    for (int s = 0; s < substeps; s++) {
        yaw_derivatives(b, y, u[0], u[1], u[2], u[3], p, &k1b, &k1r, &a);
        yaw_derivatives(b + h / 2 * k1b, y + h / 2 * k1r, u[0], u[1], u[2], u[3], p, &k2b, &k2r, &a);
        yaw_derivatives(b + h / 2 * k2b, y + h / 2 * k2r, u[0], u[1], u[2], u[3], p, &k3b, &k3r, &a);
        yaw_derivatives(b + h * k3b, y + h * k3r, u[0], u[1], u[2], u[3], p, &k4b, &k4r, &a);
        b = b + h / 6 * (k1b + 2 * k2b + 2 * k3b + k4b);
        y = y + h / 6 * (k1r + 2 * k2r + 2 * k3r + k4r);
    }
    *beta = b;
    *r = y;
}

/* wsm._yaw_residual */
static void yaw_residual(double beta, double r, double v, double delta, double bank, const WsmParams *p,
                         double *f1, double *f2) {
    double U = wsm_speed_at_roll_centre(v, beta, r, p->b), beta_dot, r_dot;
    yaw_frame(beta, r, U, delta, p, bank, &beta_dot, &r_dot);
    *f1 = beta_dot;
    *f2 = r_dot * p->I_z_yaw / (p->m_yaw * fmax(U, p->u_min));
}

/* wsm._newton_yaw */
static int newton_yaw(double v, double delta, double bank, const WsmParams *p, double beta, double r,
                      double *beta_out, double *r_out) {
    const double eps = 1e-7;
    double f1, f2;
    for (int it = 0; it < 40; it++) {
        yaw_residual(beta, r, v, delta, bank, p, &f1, &f2);
        double norm = hypot(f1, f2);
        if (norm < 1e-12) {
            *beta_out = beta;
            *r_out = r;
            return 1;
        }
        double a1, a2, b1, b2;
        yaw_residual(beta + eps, r, v, delta, bank, p, &a1, &a2);
        yaw_residual(beta, r + eps, v, delta, bank, p, &b1, &b2);
        double j11 = (a1 - f1) / eps, j21 = (a2 - f2) / eps, j12 = (b1 - f1) / eps, j22 = (b2 - f2) / eps;
        double det = j11 * j22 - j12 * j21;
        if (det == 0.0) {
            *beta_out = beta;
            *r_out = r;
            return 0;
        }
        double d_beta = -(j22 * f1 - j12 * f2) / det;
        double d_r = -(-j21 * f1 + j11 * f2) / det;
        double lam = 1.0;
        while (lam > 1e-3) {
            double g1, g2;
            yaw_residual(beta + lam * d_beta, r + lam * d_r, v, delta, bank, p, &g1, &g2);
            if (hypot(g1, g2) < norm) break;
            lam *= 0.5;
        }
        beta = beta + lam * d_beta;
        r = r + lam * d_r;
    }
    yaw_residual(beta, r, v, delta, bank, p, &f1, &f2);
    *beta_out = beta;
    *r_out = r;
    return hypot(f1, f2) < 1e-9;
}

/* wsm.solve_yaw: warm start from guess (may be NULL), retried cold */
static int solve_yaw(double v, double delta, double bank, const WsmParams *p, const double *guess,
                     double *beta_out, double *r_out) {
    if (guess && newton_yaw(v, delta, bank, p, guess[0], guess[1], beta_out, r_out)) return 1;
    const double L = p->a + p->b;
    return newton_yaw(v, delta, bank, p, atan(p->b * tan(delta) / L), v * tan(delta) / L, beta_out, r_out);
}

/* wsm._roll_residual, with the sign of a_y folded in */
static double roll_residual(double phi, double sign, double a_y, double r, const WsmParams *p) {
    double ph = sign * phi;
    return sign * (roll_torque(ph, p) * cos(ph) - p->m * p->h * (a_y + p->h * r * r * sin(ph)));
}

/* wsm.solve_roll: Newton on the rising branch from guess (or small angle), else scan */
static double solve_roll(double a_y, double r, const WsmParams *p, const double *guess) {
    const double sign = a_y >= 0 ? 1.0 : -1.0;
    double phi = (guess && sign * *guess > 0) ? sign * *guess : fmin(p->m * p->h * fabs(a_y) / p->k_r, WSM_PHI_MAX);
    for (int it = 0; it < 20; it++) {
        double slope = roll_stiffness(phi, p) * cos(phi) - roll_torque(phi, p) * sin(phi) -
                       p->m * p->h * p->h * r * r * cos(phi);
        if (!(slope > 0.0)) break;
        double step = roll_residual(phi, sign, a_y, r, p) / slope;
        phi -= step;
        if (!(phi >= 0.0 && phi <= WSM_PHI_MAX)) break;
        if (fabs(step) < 1e-13) return sign * phi;
    }
    const int n = 64;
    double lo = 0.0, hi = 0.0;
    int found = 0;
    for (int i = 1; i <= n; i++) {
        hi = WSM_PHI_MAX * i / n;
        if (roll_residual(hi, sign, a_y, r, p) >= 0.0) {
            found = 1;
            break;
        }
        lo = hi;
    }
    if (!found) return sign * WSM_PHI_MAX;
    for (int it = 0; it < 200; it++) {
        double mid = 0.5 * (lo + hi);
        if (roll_residual(mid, sign, a_y, r, p) >= 0.0)
            hi = mid;
        else
            lo = mid;
        if (hi - lo < 1e-15) break;
    }
    return sign * 0.5 * (lo + hi);
}

/* wsm.nsm_steady: the kinematic turn in the roll frame at rest; its LLT, and its roll in *phi */
static double nsm_steady(double v, double delta, const WsmParams *p, double bank, double *phi) {
    double r = v >= p->u_min ? v * tan(delta) / (p->a + p->b) : 0.0, Fn1, Fn2;
    *phi = 0.0;
    if (r == 0.0 && bank == 0.0) return 0.0;
    const double s = specific_force(v * r, bank);
    *phi = solve_roll(s, r, p, NULL);
    wsm_normal_forces(*phi, 0.0, 0.0, r, s, p, bank, &Fn1, &Fn2);
    return roll_load_transfer(*phi, Fn1, Fn2);
}

/* wsm.nsm_steady_llt */
double wsm_nsm_steady_llt(double v, double delta, const WsmParams *p, double bank) {
    double phi;
    return nsm_steady(v, delta, p, bank, &phi);
}

/* wsm.steady_state; guess (may be NULL) is a previous steady state, for a warm start */
WsmSteady wsm_steady_state(double v, double delta, const WsmParams *p, const WsmSteady *guess, double bank) {
    WsmSteady out = {0.0, 0.0, 0.0, 0.0, 0.0, 1};
    double Fn1, Fn2;
    if (v < p->u_min) { /* at rest: the NSM's lean on the slope (none on flat ground) */
        out.llt = nsm_steady(v, delta, p, bank, &out.roll);
        return out;
    }
    double beta, r, warm[2];
    const int use_warm = guess && guess->converged && guess->yaw_rate != 0.0;
    if (use_warm) {
        warm[0] = guess->beta;
        warm[1] = guess->yaw_rate;
    }
    int ok = solve_yaw(v, delta, bank, p, use_warm ? warm : NULL, &beta, &r);
    double U = wsm_speed_at_roll_centre(v, beta, r, p->b);
    double a_y = U * r * cos(beta);
    if (!ok) {
        const double slope = specific_force(0.0, bank); /* g sin(bank): the slope's own demand */
        const double demand = v * v * tan(delta) / (p->a + p->b) + slope;
        a_y = copysign(2.0 * p->C * p->S / p->m_yaw, demand) - slope;
        beta = 0.0;
        r = a_y / v;
        U = v;
    }
    const double s = specific_force(a_y, bank);
    double phi = solve_roll(s, r, p, guess ? &guess->roll : NULL);
    wsm_normal_forces(phi, 0.0, 0.0, r, s, p, bank, &Fn1, &Fn2);
    out.beta = beta;
    out.yaw_rate = r;
    out.roll = phi;
    out.a_y = a_y;
    out.llt = roll_load_transfer(phi, Fn1, Fn2);
    out.converged = ok;
    return out;
}

/* ------------------------------------------------------------- ground classes */

/* indicator.GroundClass.at */
void wsm_class_at(const WsmClass *cls, double llt, double *C, double *S) {
    double x = fabs(llt), l0 = 0.0, C0 = cls->C, S0 = cls->S;
    for (int j = 0; j < cls->n_load; j++) {
        double l1 = cls->load_llt[j], C1 = cls->load_C[j], S1 = cls->load_S[j];
        if (x < l1) {
            double w = (x - l0) / (l1 - l0);
            *C = C0 + w * (C1 - C0);
            *S = S0 + w * (S1 - S0);
            return;
        }
        l0 = l1;
        C0 = C1;
        S0 = S1;
    }
    *C = C0;
    *S = S0;
}

/* indicator.IndicatorParams.class_params */
WsmParams wsm_class_params(const WsmParams *vehicle, const WsmClass *cls, double llt) {
    WsmParams cp = *vehicle;
    wsm_class_at(cls, llt, &cp.C, &cp.S);
    return cp;
}

/* indicator.class_steady_state */
WsmSteady wsm_class_steady_state(double v, double delta, const WsmParams *vehicle, const WsmClass *cls,
                                 const WsmSteady *guess, double bank) {
    WsmParams cp = wsm_class_params(vehicle, cls, cls->n_load ? wsm_nsm_steady_llt(v, delta, vehicle, bank) : 0.0);
    return wsm_steady_state(v, delta, &cp, guess, bank);
}

/* ------------------------------------------------------------------ indicator */

static void append(char *message, int size, const char *what) {
    size_t used = strlen(message);
    if ((int)used < size - 1) snprintf(message + used, (size_t)size - used, "%s%s", used ? "; " : "", what);
}

/* GroundClass.problems: the LLTs of each class's network ascend from its own point at LLT 0
 * (each value's own range is the FMU table's, checked before: table_check_parameters) */
int wsm_classes_check(int n_classes, const WsmClass classes[], char *message, int size) {
    char what[200];
    message[0] = '\0';
    for (int k = 0; k < n_classes && k < WSM_MAX_CLASSES; k++) {
        const WsmClass *c = &classes[k];
        double last = 0.0;
        for (int j = 0; j < c->n_load && j < WSM_MAX_LOAD; j++) {
            if (!(c->load_llt[j] > last)) {
                if (j)
                    snprintf(what, sizeof what,
                             "class load_llt = %g: must be ascending in (0, 1] (class_load_llt_%d_%d: above "
                             "class_load_llt_%d_%d = %g)",
                             c->load_llt[j], k, j, k, j - 1, last);
                else
                    snprintf(what, sizeof what,
                             "class load_llt = %g: must be ascending in (0, 1] (class_load_llt_%d_0: above the "
                             "class's own point at LLT 0)",
                             c->load_llt[j], k);
                append(message, size, what);
            }
            last = c->load_llt[j];
        }
    }
    return message[0] != '\0';
}

/* IndicatorParams.problems: the rules between parameters (each one's range: the FMU table's) */
int indicator_check(const IndicatorParams *p, char *message, int size) {
    return wsm_classes_check(p->n_classes, p->classes, message, size);
}

/* indicator.initial_state */
void indicator_init(IndicatorState *s, const IndicatorParams *p) {
    (void)p;
    memset(s, 0, sizeof(*s));
}

/* indicator._filter: the dirty-derivative filter (also the controller's) */
void indicator_filter(double prev, double x, double dt, double tau, double *out, double *rate) {
    if (tau <= 0.0) {
        *out = x;
        *rate = dt > 0 ? (x - prev) / dt : 0.0;
        return;
    }
    *out = prev + dt / (tau + dt) * (x - prev);
    *rate = (x - *out) / tau;
}

/* indicator._rate_age: the age ends when the rate turns, or after a spell at or below the
 * floor longer than rate_hold; through a shorter one that keeps its sign it counts on */
IndicatorRate indicator_rate_age(int started, IndicatorRate last, double previous, double rate, double dt,
                                 double rate_floor, double rate_hold) {
    IndicatorRate out = {0.0, 0.0, 0.0};
    if (!started) return out;
    if (fabs(rate) > rate_floor) {
        const int held = last.quiet > 0.0 && rate * last.sign > 0.0 && last.quiet <= rate_hold;
        out.age = held || rate * previous > 0.0 ? last.age + dt : 0.0;
        out.sign = copysign(1.0, rate);
        return out;
    }
    out.quiet = last.quiet + dt;
    out.sign = last.sign;
    out.age = out.quiet <= rate_hold && rate * last.sign > 0.0 ? last.age + dt : 0.0;
    return out;
}

/* indicator._steering_ahead: delta + min(H, age) delta_dot, the change bounded by |delta| */
double indicator_steering_ahead(double delta, double rate, double age, double horizon) {
    const double change = fmin(horizon, age) * rate;
    const double bound = fabs(delta);
    return delta + fmax(-bound, fmin(bound, change));
}

/* indicator.ground_filter: the steady bank (low-pass at tau_bank), the excitation (the
 * second-order high-pass at tau_excitation) and the roughness (its |.|'s low-pass at
 * tau_rough, each sample clipped at ROUGH_CLIP times the roughness so far, at least ROUGH_FLOOR) */
void indicator_ground(IndicatorGround *g, int started, double bank, double dt, double tau_bank, double tau_excitation,
                      double tau_rough) {
    double rate, steady, fast, fast2, roughness;
    if (!started) {
        g->steady = bank;
        g->fast = bank;
        g->fast2 = 0.0;
        g->roughness = 0.0;
        return;
    }
    indicator_filter(g->steady, bank, dt, tau_bank, &steady, &rate);
    indicator_filter(g->fast, bank, dt, tau_excitation, &fast, &rate);
    indicator_filter(g->fast2, bank - fast, dt, tau_excitation, &fast2, &rate);
    const double clip = INDICATOR_ROUGH_CLIP * fmax(g->roughness, INDICATOR_ROUGH_FLOOR);
    const double excitation = fmin(fabs(bank - fast - fast2), clip);
    indicator_filter(g->roughness, excitation, dt, tau_rough, &roughness, &rate);
    g->steady = steady;
    g->fast = fast;
    g->fast2 = fast2;
    g->roughness = roughness;
}

/* indicator.allowance */
double indicator_allowance(double roughness, double gain) { return gain * INDICATOR_SQRT_HALF_PI * roughness; }

/* indicator.step */
IndicatorOutputs indicator_step(IndicatorState *s, double v, double delta, double yaw_rate, double bank, double dt,
                                const IndicatorParams *p) {
    double vf, df, v_dot, delta_dot;
    indicator_ground(&s->ground, s->started, bank, dt, p->tau_bank, p->tau_excitation, p->tau_rough);
    bank = s->ground.steady; /* the WSM takes the ground's steady bank */
    if (!s->started) {
        vf = v;
        df = delta;
        v_dot = delta_dot = 0.0;
    } else {
        indicator_filter(s->v_filtered, v, dt, p->tau_derivative, &vf, &v_dot);
        indicator_filter(s->delta_filtered, delta, dt, p->tau_derivative, &df, &delta_dot);
    }
    const double u[4] = {v, v_dot, delta, bank};
    const double a_err = dt / (p->tau_error + dt);
    int has_network = 0; /* IndicatorParams.has_network */
    for (int k = 0; k < p->n_classes; k++) has_network |= p->classes[k].n_load > 0;
    const double load = has_network ? wsm_nsm_steady_llt(v, delta, &p->vehicle, bank) : 0.0;
    for (int k = 0; k < p->n_classes; k++) {
        WsmParams cp = wsm_class_params(&p->vehicle, &p->classes[k], load);
        int n = wsm_substeps_for(dt, v, &cp, p->substeps);
        if (k == s->selected) { /* the roll frame follows the class selected so far */
            double x[4] = {s->yaw[k][0], s->yaw[k][1], s->roll[0], s->roll[1]};
            wsm_rk4_step(x, u, dt, &cp, n);
            s->yaw[k][0] = x[0];
            s->yaw[k][1] = x[1];
            s->roll[0] = x[2];
            s->roll[1] = x[3];
        } else {
            wsm_rk4_yaw(&s->yaw[k][0], &s->yaw[k][1], u, dt, &cp, n);
        }
        double e = s->yaw[k][1] - yaw_rate;
        s->error[k] = s->error[k] + a_err * (e * e - s->error[k]);
    }
    /* indicator._select */
    int selected = s->selected, best = 0;
    double since = s->since_change + dt;
    for (int k = 1; k < p->n_classes; k++)
        if (s->error[k] < s->error[best]) best = k;
    if (best != selected && since >= p->dwell && s->error[best] < (1.0 - p->hysteresis) * s->error[selected] &&
        s->error[selected] - s->error[best] > p->error_floor) {
        selected = best;
        since = 0.0;
    }
    WsmParams cp = wsm_class_params(&p->vehicle, &p->classes[selected], load);
    /* the steering rate is extrapolated for no longer than it has kept its sign */
    const IndicatorRate rate =
        indicator_rate_age(s->started, s->rate, s->delta_dot, delta_dot, dt, p->rate_floor, p->rate_hold);
    const double age = rate.age;
    WsmSteady future = wsm_class_steady_state(fmax(v + p->horizon * v_dot, 0.0),
                                              indicator_steering_ahead(delta, delta_dot, age, p->horizon), &p->vehicle,
                                              &p->classes[selected], s->has_steady ? &s->steady : NULL, bank);
    s->steady = future;
    s->has_steady = 1;
    const double x_out[4] = {s->yaw[selected][0], s->yaw[selected][1], s->roll[0], s->roll[1]};
    IndicatorOutputs out;
    out.llt = wsm_output_llt(x_out, u, &cp);
    out.llt_predicted = future.llt;
    const double margin = indicator_allowance(s->ground.roughness, p->excitation_gain);
    out.alarm = fabs(future.llt) + margin >= p->threshold || fabs(out.llt) >= p->threshold;
    out.selected = selected;
    out.C = cp.C;
    out.yaw_rate = s->yaw[selected][1];
    out.beta = s->yaw[selected][0];
    out.v_dot = v_dot;
    out.delta_dot = delta_dot;
    out.bank_steady = bank;
    out.allowance = margin;
    s->selected = selected;
    s->since_change = since;
    s->v_filtered = vf;
    s->delta_filtered = df;
    s->started = 1;
    s->delta_dot = delta_dot;
    s->rate = rate;
    return out;
}
