/* wsm_data.h -- the WSM FMU's data block: plain old data (inputs, parameters, indicator
 * state, outputs, the sampler), so the FMI plumbing can copy it for FMU states. */
#ifndef ATVSIM_WSM_DATA_H
#define ATVSIM_WSM_DATA_H

#include "sample_hold.h"
#include "wsm_core.h"

typedef struct {
    double v, delta, yaw_rate_measured, bank_angle; /* inputs [m/s], [rad], [rad/s], [rad] */
    IndicatorParams p;
    IndicatorState s;
    IndicatorOutputs out;     /* the outputs shown (held between samples) */
    double sample_period;     /* parameter T [s] (controllers/sampling.py) */
    int vehicle_set;          /* parameter: 0 as set, 1..4 a compiled-in learnt set */
    AtvSampler sampler;       /* the sample counter */
    IndicatorOutputs pending; /* the last sample's outputs, shown at the next instant */
    char message[512];
} WsmData;

#endif
