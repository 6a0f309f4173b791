/*
 * model.c -- the estimator FMU: estimator_core.c behind the table-driven variables of
 * fmus/c/common/table_model.c (the tables are generated into vars.c by fmus/ctable.py).
 */
#include "atvsim_model.h"
#include "estimator_data.h"
#include "table_model.h"

size_t model_size(void) { return sizeof(EstimatorData); }

void model_reset_hook(void *model) { (void)model; }

AtvStatus model_initialize(void *model, fmi2Real t0, const char **message) {
    EstimatorData *m = (EstimatorData *)model;
    (void)t0;
    /* each parameter's range (the table's), then the rule between them */
    if (table_check_parameters(m, m->message, (int)sizeof(m->message)) ||
        estimator_check(&m->p, m->message, (int)sizeof(m->message))) {
        *message = m->message;
        return ATV_FAILED;
    }
    estimator_init(&m->s, m->out, &m->stationary);
    return ATV_OK;
}

AtvStatus model_do_step(void *model, fmi2Real t, fmi2Real h, const char **message) {
    EstimatorData *m = (EstimatorData *)model;
    (void)t;
    (void)message;
    estimator_step(&m->s, &m->p, m->reading, h, m->out, &m->stationary);
    return ATV_OK;
}
