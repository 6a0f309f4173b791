/* wsm_data.h -- the WSM FMU's data block: plain old data (inputs, parameters, indicator
 * state, outputs), so the FMI plumbing can copy it for FMU states. */
#ifndef ATVSIM_WSM_DATA_H
#define ATVSIM_WSM_DATA_H

#include "wsm_core.h"

typedef struct {
    double v, delta, yaw_rate_measured, bank_angle; /* inputs [m/s], [rad], [rad/s], [rad] */
    IndicatorParams p;
    IndicatorState s;
    IndicatorOutputs out;
    char message[512];
} WsmData;

#endif
