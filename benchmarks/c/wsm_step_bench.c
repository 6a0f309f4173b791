#define _POSIX_C_SOURCE 199309L
/* Bare cost of one indicator step (fmus/wsm/wsm_core.c), without FMI.
 * Usage: wsm_step_bench N  -> prints ns per step. Parameters: the FMU's defaults are
 * not read here; a representative set is given below (two classes on high and low
 * grip, each with a ground classes network of three load points, at least 2 substeps),
 * and the inputs follow a steering ramp at 7 m/s. */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "wsm_core.h"

int main(int argc, char **argv) {
    long n = argc > 1 ? atol(argv[1]) : 100000;
    int classes = argc > 2 ? atoi(argv[2]) : 4;
    IndicatorParams p = {
        /* the ISM's learnt roll frame (fmus/wsm/vehicles/ISM_nopilot.json, 2026-12-18):
         * h, k_r, b_r, then C, S, u_min, then the roll centre h_rc and the lift (phi_lift, k_lift) */
        .vehicle = {250, 17, 43, 49, 250, 73.65, 0.7, 0.55, 0.95, 0.509, 13522, 149, 1e5, 0.012, 1.5, 0.750, 0.0199,
                    0.99},
        .n_classes = classes,
        .horizon = 2, .threshold = 0.8, .tau_derivative = 0.3, .tau_error = 0.3, .hysteresis = 0.3,
        .error_floor = 1e-4, .dwell = 0.5, .substeps = 2};
    const double mus[4] = {1.0, 0.7, 0.45, 0.3};
    for (int k = 0; k < classes; k++) { /* each class with a network of 3 points, as learnt */
        WsmClass *c = &p.classes[k];
        c->C = 1e5;
        c->S = 0.01226 * mus[k % 4];
        c->n_load = 2;
        for (int j = 0; j < 2; j++) {
            c->load_llt[j] = 0.5 * (j + 1);
            c->load_C[j] = 1e5;
            c->load_S[j] = c->S * (1.0 - 0.02 * (j + 1));
        }
    }
    IndicatorState s;
    indicator_init(&s, &p);
    struct timespec a, b;
    double sink = 0;
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (long i = 0; i < n; i++) {
        double t = (i % 1000) * 0.01;
        IndicatorOutputs o = indicator_step(&s, 7.0, 0.0017 * t, 0.0024 * t, 0.0, 0.01, &p);
        sink += o.llt_predicted;
        if (i % 1000 == 999) indicator_init(&s, &p);
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    double ns = ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / n;
    printf("%.1f %g\n", ns, sink);
    return 0;
}
