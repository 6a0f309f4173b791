/*
 * table_model.h -- table-driven FMI variables for models whose data block is a
 * plain-old-data struct: each value reference maps to (field offset, causality, start).
 *
 * A model built this way provides its struct, a generated vars.c (fmus/ctable.py: the
 * tables below and ATV_MODEL_GUID, from the same table as modelDescription.xml), and:
 *   model_size(), model_reset_hook(), model_initialize(), model_do_step()
 * table_model.c implements model_reset(), every model_get_x/model_set_x and
 * model_bad_value_text of atvsim_model.h from the tables, and table_check_parameters.
 * The ranges in the tables are the models' own (controllers/*.py RANGES, read by
 * fmus/ctable.py): the model description's min and max are the same numbers.
 */
#ifndef ATVSIM_TABLE_MODEL_H
#define ATVSIM_TABLE_MODEL_H

#include <stddef.h>

enum { TABLE_INPUT = 0, TABLE_PARAMETER = 1, TABLE_OUTPUT = 2 };

typedef struct {
    size_t offset;    /* of the field in the model's data block */
    int causality;    /* TABLE_INPUT, TABLE_PARAMETER or TABLE_OUTPUT */
    double start;     /* start value (Integer and Boolean: converted) */
    double lo, hi;    /* a parameter's valid range (+-HUGE_VAL: unbounded); outside, or NaN, is refused */
    const char *name; /* the variable's name in modelDescription.xml */
    const char *unit; /* its unit ("" for none or "1"), for messages */
} TableVar;

/* Defined by the generated vars.c; Real fields are double, Integer and Boolean int. */
extern const TableVar TABLE_REAL[];
extern const TableVar TABLE_INTEGER[];
extern const TableVar TABLE_BOOLEAN[];
extern const unsigned TABLE_N_REAL, TABLE_N_INTEGER, TABLE_N_BOOLEAN;

/* One parameter value of a compiled-in parameter set: the field's offset, whether it is
 * an int (Integer) or a double (Real) field, and the value. */
typedef struct {
    size_t offset;
    int integer;
    double value;
} TableAssign;

/* The model's compiled-in parameter sets (fmus/ctable.py TableModel.sets; none: 0):
 * set k (1..TABLE_N_SETS) is TABLE_SETS[(k - 1)*TABLE_SET_SIZE ...], named TABLE_SET_NAMES[k - 1]. */
extern const unsigned TABLE_N_SETS, TABLE_SET_SIZE;
extern const TableAssign TABLE_SETS[];
extern const char *const TABLE_SET_NAMES[];

/* Write parameter set k (1..TABLE_N_SETS) into the model's fields, as if each value were
 * set one by one; returns 0 (nothing written) for any other k. */
int table_apply_set(void *model, int k);

/* Called by model_reset() after every variable got its start value. */
void model_reset_hook(void *model);

/* Check every parameter against its range (the same lo, hi by which model_set_x refuses
 * a value), as a model's model_initialize does first: returns 0 when all are in range,
 * else writes "name = value: must be in [lo, hi] unit" for each one that is not into
 * message[size] ("; "-separated) and returns their number. What one range cannot say
 * (rules between parameters) is the model's own check. */
int table_check_parameters(const void *model, char *message, int size);

#endif /* ATVSIM_TABLE_MODEL_H */
