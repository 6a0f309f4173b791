/*
 * model.c -- the corrective-controller FMU: limiter_core.c (and the WSM's steady-state
 * solve) behind the table-driven variables of fmus/c/common/table_model.c, sampled every
 * sample_period whatever the communication step (sample_hold.h).
 */
#include <string.h>

#include "atvsim_model.h"
#include "ctl_data.h"
#include "table_model.h"

size_t model_size(void) { return sizeof(CtlData); }

void model_reset_hook(void *model) { (void)model; }

AtvStatus model_initialize(void *model, fmi2Real t0, const char **message) {
    CtlData *m = (CtlData *)model;
    /* each parameter's range (the table's), the vehicle set over the parameters as set,
     * then the rules between parameters */
    if (table_check_parameters(m, m->message, (int)sizeof(m->message))) {
        *message = m->message;
        return ATV_FAILED;
    }
    table_apply_set(m, m->vehicle_set);
    if (limiter_check(&m->p, m->message, (int)sizeof(m->message))) {
        *message = m->message;
        return ATV_FAILED;
    }
    memset(&m->s, 0, sizeof(m->s));
    memset(&m->out, 0, sizeof(m->out));
    m->out.v_cmd = m->v_rider;
    m->out.delta_cmd = m->delta_rider;
    m->pending = m->out;
    atv_sampler_start(&m->sampler, t0);
    return ATV_OK;
}

AtvStatus model_do_step(void *model, fmi2Real t, fmi2Real h, const char **message) {
    CtlData *m = (CtlData *)model;
    const double T = m->sample_period, end = t + h;
    (void)message;
    while (atv_sampler_due(&m->sampler, T, end)) {
        if (m->sampler.pending) m->out = m->pending; /* shown at this sample's instant */
        m->pending = limiter_step(&m->s, m->v_rider, m->delta_rider, m->v_measured, m->selected_class,
                                  m->bank_angle, m->yaw_rate_measured, T, &m->p);
        atv_sampler_taken(&m->sampler);
    }
    if (atv_sampler_shown(&m->sampler, T, end)) {
        m->out = m->pending;
        m->sampler.pending = 0;
    }
    return ATV_OK;
}
