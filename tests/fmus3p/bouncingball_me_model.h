/* The model-exchange bouncing ball shared by bouncingball_me.c (FMI 2.0) and
 * bouncingball3_me.c (FMI 3.0); the includer defines BOUNCES_VR. */
#define TINY_ME
#define NX 2
#define NZ 1
typedef struct { double h, v, g, e, dh, dv; int bounces, resting; } Model;
static void m_reset(Model *m) {
    m->h = 1.0; m->v = 0.0; m->g = 9.81; m->e = 0.7; m->dh = m->dv = 0; m->bounces = m->resting = 0;
}
static void m_x(Model *m, double x[]) { x[0] = m->h; x[1] = m->v; }
static void m_set_x(Model *m, const double x[]) { m->h = x[0]; m->v = x[1]; }
static void m_der(Model *m, double t, double dx[]) {
    (void)t;
    dx[0] = m->dh = m->resting ? 0.0 : m->v;
    dx[1] = m->dv = m->resting ? 0.0 : -m->g;
}
static void m_z(Model *m, double t, double z[]) { (void)t; z[0] = m->resting ? 1.0 : m->h; }
static int m_event(Model *m, double t) {
    (void)t;
    if (m->resting || m->h > 0 || m->v >= 0) return 0;
    m->h = 0.0;
    m->v = -m->e * m->v;
    m->bounces++;
    if (m->v < 0.1) m->v = 0.0, m->resting = 1;
    return 1;
}
static double *m_real(Model *m, unsigned vr) {
    return vr == 0 ? &m->h : vr == 1 ? &m->v : vr == 2 ? &m->g : vr == 3 ? &m->e : vr == 4 ? &m->dh
         : vr == 5 ? &m->dv : vr == 7 ? &m->h : 0; /* 7: the event indicator (FMI 3.0 declares it) */
}
static int *m_int(Model *m, unsigned vr) { return vr == BOUNCES_VR ? &m->bounces : 0; }
static int *m_bool(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
