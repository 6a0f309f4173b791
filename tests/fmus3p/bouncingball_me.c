/* The bouncing ball as a model-exchange FMU: h' = v, v' = -g; the event indicator h
 * crosses zero at an impact, where v <- -e v. Below 0.1 m/s after an impact the ball
 * rests. Real vr: 0 h, 1 v (outputs, states), 2 g, 3 e (parameters), 4 der(h), 5 der(v);
 * Integer vr 0: bounces (output). */
#define MODEL_GUID "{1a5c2e44-0b9e-4c52-9d7e-3e5f6c7d8ee1}"
#define BOUNCES_VR 0
#include "bouncingball_me_model.h"
static char *m_str(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
#include "tiny_fmi2.h"
