/* estimator_data.h -- the estimator FMU's data block: plain old data (the readings, the
 * parameters, the estimator's state, the outputs), so the FMI plumbing can copy it for
 * FMU states. */
#ifndef ATVSIM_ESTIMATOR_DATA_H
#define ATVSIM_ESTIMATOR_DATA_H

#include "estimator_core.h"

typedef struct {
    double reading[ESTIMATOR_INPUTS]; /* inputs, SI, in estimator.INPUTS' order */
    EstimatorParams p;
    EstimatorState s;
    double out[ESTIMATOR_OUTPUTS]; /* outputs, in estimator.OUTPUTS' order */
    int stationary;                /* the last output, a Boolean */
    char message[512];
} EstimatorData;

#endif
