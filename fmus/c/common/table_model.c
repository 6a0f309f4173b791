/*
 * table_model.c -- model_reset and the model_get_x/model_set_x of atvsim_model.h for
 * table-driven models (see table_model.h).
 */
#include <string.h>

#include "atvsim_model.h"
#include "table_model.h"

#define FIELD(model, var, type) ((type *)((char *)(model) + (var).offset))
#define CFIELD(model, var, type) ((const type *)((const char *)(model) + (var).offset))

void model_reset(void *model) {
    memset(model, 0, model_size());
    for (unsigned i = 0; i < TABLE_N_REAL; i++) *FIELD(model, TABLE_REAL[i], double) = TABLE_REAL[i].start;
    for (unsigned i = 0; i < TABLE_N_INTEGER; i++) *FIELD(model, TABLE_INTEGER[i], int) = (int)TABLE_INTEGER[i].start;
    for (unsigned i = 0; i < TABLE_N_BOOLEAN; i++) *FIELD(model, TABLE_BOOLEAN[i], int) = TABLE_BOOLEAN[i].start != 0;
    model_reset_hook(model);
}

static AtvStatus settable(const TableVar *var, AtvPhase phase) {
    if (var->causality == TABLE_OUTPUT) return ATV_NOT_SETTABLE;
    if (var->causality == TABLE_PARAMETER && phase == ATV_PHASE_STEPPING) return ATV_NOT_SETTABLE;
    return ATV_OK;
}

/* A parameter outside its range [lo, hi], or NaN, is refused (ATV_BAD_VALUE). */
static AtvStatus in_range(const TableVar *var, double value) {
    if (var->causality != TABLE_PARAMETER) return ATV_OK;
    return value >= var->lo && value <= var->hi ? ATV_OK : ATV_BAD_VALUE;
}

AtvStatus model_get_real(const void *model, fmi2ValueReference vr, fmi2Real *value) {
    if (vr >= TABLE_N_REAL) return ATV_UNKNOWN_VR;
    *value = *CFIELD(model, TABLE_REAL[vr], double);
    return ATV_OK;
}

AtvStatus model_set_real(void *model, fmi2ValueReference vr, fmi2Real value, AtvPhase phase) {
    if (vr >= TABLE_N_REAL) return ATV_UNKNOWN_VR;
    AtvStatus st = settable(&TABLE_REAL[vr], phase);
    if (st == ATV_OK) st = in_range(&TABLE_REAL[vr], value);
    if (st == ATV_OK) *FIELD(model, TABLE_REAL[vr], double) = value;
    return st;
}

AtvStatus model_get_integer(const void *model, fmi2ValueReference vr, fmi2Integer *value) {
    if (vr >= TABLE_N_INTEGER) return ATV_UNKNOWN_VR;
    *value = *CFIELD(model, TABLE_INTEGER[vr], int);
    return ATV_OK;
}

AtvStatus model_set_integer(void *model, fmi2ValueReference vr, fmi2Integer value, AtvPhase phase) {
    if (vr >= TABLE_N_INTEGER) return ATV_UNKNOWN_VR;
    AtvStatus st = settable(&TABLE_INTEGER[vr], phase);
    if (st == ATV_OK) st = in_range(&TABLE_INTEGER[vr], (double)value);
    if (st == ATV_OK) *FIELD(model, TABLE_INTEGER[vr], int) = value;
    return st;
}

AtvStatus model_get_boolean(const void *model, fmi2ValueReference vr, fmi2Boolean *value) {
    if (vr >= TABLE_N_BOOLEAN) return ATV_UNKNOWN_VR;
    *value = *CFIELD(model, TABLE_BOOLEAN[vr], int) ? fmi2True : fmi2False;
    return ATV_OK;
}

AtvStatus model_set_boolean(void *model, fmi2ValueReference vr, fmi2Boolean value, AtvPhase phase) {
    if (vr >= TABLE_N_BOOLEAN) return ATV_UNKNOWN_VR;
    AtvStatus st = settable(&TABLE_BOOLEAN[vr], phase);
    if (st == ATV_OK) *FIELD(model, TABLE_BOOLEAN[vr], int) = value != fmi2False;
    return st;
}
