/*
 * _kernel.c -- the macro step of cosim.algorithm.FixedStepAlgorithm, in C.
 *
 * Same semantics as FixedStepAlgorithm.do_step (see algorithm.py), for the common
 * case it covers: FMI 2.0 slaves, Real connections, gain/offset, one-step delays,
 * decimation, Jacobi and Gauss-Seidel, hold (no linear extrapolation). The Python
 * side builds one atv_node per slave in stepping order and keeps every array alive.
 *
 * No FMI header is needed: only fmi2DoStep, fmi2SetReal and fmi2GetReal are called,
 * through the function pointers the Python side found in the FMU's library.
 * Status values are FMI 2.0's: 0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal.
 */
#include <stddef.h>
#include <string.h>

typedef int (*do_step_fn)(void *, double, double, int);
typedef int (*set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*get_real_fn)(void *, const unsigned int *, size_t, double *);

enum { CALL_NONE = 0, CALL_SET = 1, CALL_STEP = 2, CALL_GET = 3 };

typedef struct {
    void *component;
    do_step_fn do_step;
    set_real_fn set_real;
    get_real_fn get_real;
    long long factor;
    long long n_in;
    const unsigned int *in_vr;
    double *in_val;
    const long long *src_node; /* per input: index of the source node      */
    const long long *src_pos;  /* per input: position in its published[]   */
    const double *gain;
    const double *offset;
    const int *delayed;
    long long n_out;
    const unsigned int *out_vr;
    double *published; /* n_out: visible to others                      */
    double *at_start;  /* n_out: published at the start of this macro step */
    double *pending;   /* n_out: produced, visible from pending_k         */
    long long pending_k;
    int has_pending;
    int status;      /* worst status returned in this macro step */
    int failed_call; /* the call that returned it (CALL_*)      */
    int box_id;      /* the component's index in the black box  */
} atv_node;

/* The black box of a supervised run (cosim/blackbox.py, class Box): written before each
 * FMI call, so that the supervisor can name the call when an FMU ends the process. */
typedef struct {
    int state; /* 1 while a call is under way */
    int component;
    int call;
    int ended;
    double time;
    long long k;
    int code;
    int calls;
    int stepping;
    int pad;
} atv_box;

#define ENTER(NODE, CALL, T)                                                                                  \
    if (box) {                                                                                                \
        box->component = (NODE)->box_id;                                                                      \
        box->call = (CALL);                                                                                   \
        box->time = (T);                                                                                      \
        box->state = box->calls = 1;                                                                          \
    }
#define LEAVE()                                                                                               \
    if (box)                                                                                                  \
        box->state = 0;

static void note(atv_node *node, int status, int call) {
    if (status > node->status) {
        node->status = status;
        node->failed_call = call;
    }
}

/* One macro step k -> k+1 of every due node; returns the worst status. box: the black
 * box (NULL in process). */
int atv_step(atv_node *nodes, long long n, long long k, double t0, double h, int gauss_seidel,
             volatile atv_box *box) {
    const double t = t0 + (double)k * h;
    int worst = 0;
    for (long long i = 0; i < n; i++) {
        atv_node *node = &nodes[i];
        node->status = 0;
        node->failed_call = CALL_NONE;
        if (node->has_pending && node->pending_k <= k) {
            memcpy(node->published, node->pending, (size_t)node->n_out * sizeof(double));
            node->has_pending = 0;
        }
        if (node->n_out)
            memcpy(node->at_start, node->published, (size_t)node->n_out * sizeof(double));
    }
    for (long long i = 0; i < n; i++) {
        atv_node *node = &nodes[i];
        if (node->factor != 1 && k % node->factor)
            continue;
        if (node->n_in) {
            for (long long j = 0; j < node->n_in; j++) {
                const atv_node *src = &nodes[node->src_node[j]];
                const double v = (node->delayed[j] ? src->at_start : src->published)[node->src_pos[j]];
                node->in_val[j] = v * node->gain[j] + node->offset[j];
            }
            ENTER(node, CALL_SET, t)
            int s = node->set_real(node->component, node->in_vr, (size_t)node->n_in, node->in_val);
            LEAVE()
            note(node, s, CALL_SET);
            if (s > 1)
                goto done;
        }
        {
            ENTER(node, CALL_STEP, t)
            int s = node->do_step(node->component, t, (double)node->factor * h, 1);
            LEAVE()
            note(node, s, CALL_STEP);
            if (s > 2)
                goto done;
        }
        if (node->n_out) {
            const int now = gauss_seidel && node->factor == 1;
            double *dest = now ? node->published : node->pending;
            ENTER(node, CALL_GET, t)
            int s = node->get_real(node->component, node->out_vr, (size_t)node->n_out, dest);
            LEAVE()
            note(node, s, CALL_GET);
            if (!now) {
                node->has_pending = 1;
                node->pending_k = k + node->factor;
            }
        }
    done:
        if (node->status > worst)
            worst = node->status;
    }
    return worst;
}
