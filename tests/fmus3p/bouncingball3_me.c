/* The bouncing ball of bouncingball_me.c as an FMI 3.0 model-exchange FMU, the same model
 * code. Float64 vr: 0 h, 1 v, 2 g, 3 e, 4 der(h), 5 der(v), 7 the event indicator; Int32
 * vr 6: bounces. */
#define MODEL_GUID "{1a5c2e44-0b9e-4c52-9d7e-3e5f6c7d8e31}"
#define BOUNCES_VR 6
#include "bouncingball_me_model.h"
#include "tiny_fmi3.h"
