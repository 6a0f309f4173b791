/* The Van der Pol oscillator of vanderpol.c as an FMI 3.0 FMU: the same model code. */
#define MODEL_GUID "{8c4e810f-3df3-4a00-8276-176fa3c9f003}"
#include "vanderpol_model.h"
#include "tiny_fmi3.h"
