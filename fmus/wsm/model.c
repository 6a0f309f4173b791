/*
 * model.c -- the WSM indicator FMU: wsm_core.c behind the table-driven variables of
 * fmus/c/common/table_model.c (the tables are generated into vars.c by fmus/ctable.py),
 * sampled every sample_period whatever the communication step (sample_hold.h).
 */
#include <stdio.h>
#include <string.h>

#include "atvsim_model.h"
#include "table_model.h"
#include "wsm_data.h"

size_t model_size(void) { return sizeof(WsmData); }

void model_reset_hook(void *model) {
    WsmData *m = (WsmData *)model;
    indicator_init(&m->s, &m->p);
}

AtvStatus model_initialize(void *model, fmi2Real t0, const char **message) {
    WsmData *m = (WsmData *)model;
    /* each parameter's range (the table's), the vehicle set over the parameters as set,
     * then the rules between parameters */
    if (table_check_parameters(m, m->message, (int)sizeof(m->message))) {
        *message = m->message;
        return ATV_FAILED;
    }
    table_apply_set(m, m->vehicle_set);
    if (indicator_check(&m->p, m->message, (int)sizeof(m->message))) {
        *message = m->message;
        return ATV_FAILED;
    }
    indicator_init(&m->s, &m->p);
    memset(&m->out, 0, sizeof(m->out));
    m->out.C = m->p.classes[0].C;
    m->pending = m->out;
    atv_sampler_start(&m->sampler, t0);
    return ATV_OK;
}

AtvStatus model_do_step(void *model, fmi2Real t, fmi2Real h, const char **message) {
    WsmData *m = (WsmData *)model;
    const double T = m->sample_period, end = t + h;
    while (atv_sampler_due(&m->sampler, T, end)) {
        if (m->sampler.pending) m->out = m->pending; /* shown at this sample's instant */
        m->pending = indicator_step(&m->s, m->v, m->delta, m->yaw_rate_measured, m->bank_angle, T, &m->p);
        atv_sampler_taken(&m->sampler);
        if (!(m->pending.llt == m->pending.llt) || !(m->pending.llt_predicted == m->pending.llt_predicted)) {
            snprintf(m->message, sizeof(m->message),
                     "the LLT is not a number at t = %g s (inputs v = %g, delta = %g)",
                     atv_sampler_instant(&m->sampler, T), m->v, m->delta);
            *message = m->message;
            return ATV_FAILED;
        }
    }
    if (atv_sampler_shown(&m->sampler, T, end)) {
        m->out = m->pending;
        m->sampler.pending = 0;
    }
    return ATV_OK;
}
