/* ctl_data.h -- the controller FMU's data block (plain old data, the sampler included). */
#ifndef ATVSIM_CTL_DATA_H
#define ATVSIM_CTL_DATA_H

#include "limiter_core.h"
#include "sample_hold.h"

typedef struct {
    double v_rider, delta_rider, v_measured, bank_angle, yaw_rate_measured; /* inputs, SI */
    int selected_class;                                /* input: the WSM's ground class       */
    LimiterParams p;
    LimiterState s;
    LimiterOutputs out;     /* the commands shown (held between samples) */
    double sample_period;   /* parameter T [s] (controllers/sampling.py) */
    int vehicle_set;        /* parameter: 0 as set, 1..4 a compiled-in learnt set */
    AtvSampler sampler;     /* the sample counter */
    LimiterOutputs pending; /* the last sample's commands, shown at the next instant */
    char message[512];
} CtlData;

#endif
