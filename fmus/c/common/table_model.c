/*
 * table_model.c -- model_reset, the model_get_x/model_set_x and model_bad_value_text of
 * atvsim_model.h for table-driven models, and their parameters' range check at
 * initialisation (see table_model.h).
 */
#include <stdio.h>
#include <stdlib.h>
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

/* x with up to 15 significant digits (as controllers/ranges.py number_text), or 17 when
 * 15 do not give x back (a value one step past a bound must not print as the bound). */
static void number(double x, char *buf, size_t size) {
    snprintf(buf, size, "%.15g", x);
    if (strtod(buf, NULL) != x) snprintf(buf, size, "%.17g", x);
}

/* "name = value: must be in [lo, hi] unit" (Integer: "must be an integer in [lo, hi]"),
 * as controllers/ranges.py Range.problem words it. */
static void range_text(const TableVar *var, int integer, double value, char *buf, size_t size) {
    char v[32], lo[32], hi[32];
    number(value, v, sizeof v);
    number(var->lo, lo, sizeof lo);
    number(var->hi, hi, sizeof hi);
    snprintf(buf, size, "%s = %s: must be %s[%s, %s]%s%s", var->name, v, integer ? "an integer in " : "in ", lo, hi,
             var->unit[0] ? " " : "", var->unit);
}

static const TableVar *table_var(AtvType type, fmi2ValueReference vr) {
    if (type == ATV_TYPE_REAL) return vr < TABLE_N_REAL ? &TABLE_REAL[vr] : NULL;
    if (type == ATV_TYPE_INTEGER) return vr < TABLE_N_INTEGER ? &TABLE_INTEGER[vr] : NULL;
    return NULL;
}

int model_bad_value_text(AtvType type, fmi2ValueReference vr, double value, char *buf, size_t size) {
    const TableVar *var = table_var(type, vr);
    if (!var || var->causality != TABLE_PARAMETER) return 0;
    range_text(var, type == ATV_TYPE_INTEGER, value, buf, size);
    return 1;
}

static void append(char *message, int size, const char *what) {
    size_t used = strlen(message);
    if ((int)used < size - 1) snprintf(message + used, (size_t)size - used, "%s%s", used ? "; " : "", what);
}

int table_check_parameters(const void *model, char *message, int size) {
    char what[256];
    int bad = 0;
    message[0] = '\0';
    for (unsigned i = 0; i < TABLE_N_REAL; i++) {
        double value = *CFIELD(model, TABLE_REAL[i], double);
        if (in_range(&TABLE_REAL[i], value) == ATV_OK) continue;
        range_text(&TABLE_REAL[i], 0, value, what, sizeof what);
        append(message, size, what);
        bad++;
    }
    for (unsigned i = 0; i < TABLE_N_INTEGER; i++) {
        double value = (double)*CFIELD(model, TABLE_INTEGER[i], int);
        if (in_range(&TABLE_INTEGER[i], value) == ATV_OK) continue;
        range_text(&TABLE_INTEGER[i], 1, value, what, sizeof what);
        append(message, size, what);
        bad++;
    }
    return bad;
}

int table_apply_set(void *model, int k) {
    if (k < 1 || (unsigned)k > TABLE_N_SETS) return 0;
    const TableAssign *row = &TABLE_SETS[(size_t)(k - 1) * TABLE_SET_SIZE];
    for (unsigned i = 0; i < TABLE_SET_SIZE; i++, row++) {
        if (row->integer)
            *(int *)((char *)model + row->offset) = (int)row->value;
        else
            *(double *)((char *)model + row->offset) = row->value;
    }
    return 1;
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
