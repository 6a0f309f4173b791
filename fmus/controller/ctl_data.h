/* ctl_data.h -- the controller FMU's data block (plain old data). */
#ifndef ATVSIM_CTL_DATA_H
#define ATVSIM_CTL_DATA_H

#include "limiter_core.h"

typedef struct {
    double v_rider, delta_rider, v_measured, bank_angle, yaw_rate_measured; /* inputs, SI */
    int selected_class;                                /* input: the WSM's ground class       */
    LimiterParams p;
    LimiterState s;
    LimiterOutputs out;
    char message[512];
} CtlData;

#endif
