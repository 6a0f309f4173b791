/* Van der Pol oscillator x0'' - mu (1 - x0^2) x0' + x0 = 0; RK4 with 10 substeps per doStep.
 * No inputs. Real vr: 0 x0, 1 x1 (outputs), 2 mu (parameter). */
#define MODEL_GUID "{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
#include "vanderpol_model.h"
static char *m_str(Model *m, unsigned vr) { (void)m, (void)vr; return 0; }
#include "tiny_fmi2.h"
