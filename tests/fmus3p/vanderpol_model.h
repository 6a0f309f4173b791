/* The Van der Pol model shared by vanderpol.c (FMI 2.0) and vanderpol3.c (FMI 3.0):
 * x0'' - mu (1 - x0^2) x0' + x0 = 0, RK4 with 10 substeps per doStep. */
typedef struct { double x0, x1, mu; } Model;
static void m_reset(Model *m) { m->x0 = 2.0; m->x1 = 0.0; m->mu = 1.0; }
static void f(const Model *m, double x0, double x1, double *d0, double *d1) {
    *d0 = x1;
    *d1 = m->mu * (1.0 - x0 * x0) * x1 - x0;
}
static int m_step(Model *m, double t, double h) {
    (void)t;
    double dt = h / 10;
    for (int k = 0; k < 10; k++) {
        double a0, a1, b0, b1, c0, c1, d0, d1;
        f(m, m->x0, m->x1, &a0, &a1);
        f(m, m->x0 + dt / 2 * a0, m->x1 + dt / 2 * a1, &b0, &b1);
        f(m, m->x0 + dt / 2 * b0, m->x1 + dt / 2 * b1, &c0, &c1);
        f(m, m->x0 + dt * c0, m->x1 + dt * c1, &d0, &d1);
        m->x0 += dt / 6 * (a0 + 2 * b0 + 2 * c0 + d0);
        m->x1 += dt / 6 * (a1 + 2 * b1 + 2 * c1 + d1);
    }
    return 0;
}
static double *m_real(Model *m, unsigned vr) { return vr == 0 ? &m->x0 : vr == 1 ? &m->x1 : vr == 2 ? &m->mu : 0; }
static int *m_int(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
static int *m_bool(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
