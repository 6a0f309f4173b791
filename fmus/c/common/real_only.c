/*
 * real_only.c -- the Integer and Boolean half of atvsim_model.h for a model that has
 * Real variables only (atvsim_bench_block, atvsim_signals): every value reference
 * is unknown.
 */
#include "atvsim_model.h"

AtvStatus model_get_integer(const void *model, fmi2ValueReference vr, fmi2Integer *value) {
    (void)model, (void)vr, (void)value;
    return ATV_UNKNOWN_VR;
}
AtvStatus model_set_integer(void *model, fmi2ValueReference vr, fmi2Integer value, AtvPhase phase) {
    (void)model, (void)vr, (void)value, (void)phase;
    return ATV_UNKNOWN_VR;
}
AtvStatus model_get_boolean(const void *model, fmi2ValueReference vr, fmi2Boolean *value) {
    (void)model, (void)vr, (void)value;
    return ATV_UNKNOWN_VR;
}
AtvStatus model_set_boolean(void *model, fmi2ValueReference vr, fmi2Boolean value, AtvPhase phase) {
    (void)model, (void)vr, (void)value, (void)phase;
    return ATV_UNKNOWN_VR;
}
