/*
 * estimator_core.c: the driver of the generated estimator (estimator_core.h). It computes no equation:
 * each call below is a function generated from the Python source of the same name (estimator.py), in
 * the order of ContactForceEstimator.update and estimator_step there. A generated function writes its
 * results after it has read its arguments, so a state is stepped in place.
 */
#include "estimator_core.h"
#include "estimator_equations.h"  /* generated from the Python source (fmu_build/equations.py) */

#include <string.h>

void estimator_init(EstimatorCore *core, const VehicleParameters *vehicle, const ObserverSettings *settings)
{
    memset(core, 0, sizeof *core);  /* padding too, so that cores compare byte for byte */
    core->vehicle = *vehicle;
    core->settings = *settings;
    /* VehicleParameters: a NaN (FMU: negative) roll-centre height means the axle CG height */
    if (!(core->vehicle.h_rc_f >= 0.0))
        core->vehicle.h_rc_f = core->vehicle.h_a_f;
    if (!(core->vehicle.h_rc_r >= 0.0))
        core->vehicle.h_rc_r = core->vehicle.h_a_r;
    estimator_constants(&core->vehicle, &core->settings, core->constants);
    estimator_reset(core);
}

void estimator_reset(EstimatorCore *core)
{
    EstimatorState *s = &core->state;
    s->taken = 0.0;
    s->t_last = 0.0;
    estimator_start(&core->vehicle, &core->settings, s->x);
    memcpy(s->before, s->x, sizeof s->x);
}

int estimator_has_sample_at(const EstimatorCore *core, double t)
{
    return core->state.taken != 0.0 && same_sample_time(t, core->state.t_last) != 0.0;
}

int estimator_update(EstimatorCore *core, double t, const double inputs[INPUT_COUNT])
{
    EstimatorState *s = &core->state;
    double sample[SAMPLE_LENGTH], count, j;

    if (estimator_has_sample_at(core, t)) {
        t = s->t_last;  /* a sample at the time of the last one replaces it */
        memcpy(s->x, s->before, sizeof s->x);
    } else if (s->taken != 0.0 && t < s->t_last) {
        return -1;  /* before the last sample: nothing changed */
    }
    memcpy(s->before, s->x, sizeof s->x);
    s->taken = 1.0;
    s->t_last = t;
    estimator_prepare(s->before, t, inputs, core->constants, &core->vehicle, &core->settings, s->x, sample);
    count = estimator_substeps(s->x, sample, &core->settings);
    for (j = 0.0; j < count; j += 1.0)
        estimator_substep(s->x, sample, j, &core->settings, s->x);
    estimator_finish(s->before, s->x, sample, t, core->constants, &core->vehicle, &core->settings, s->x);
    return 0;
}

void estimator_super_twisting_gains(const ObserverSettings *settings, double alpha[CHANNEL_COUNT],
                                    double lambda_[CHANNEL_COUNT])
{
    super_twisting_gains(settings, alpha, lambda_);
}

double estimator_static_roll_damping_ratio(const VehicleParameters *vehicle)
{
    return static_roll_damping_ratio(vehicle);
}

double estimator_levant_bound(double alpha, double lambda_)
{
    return levant_bound(alpha, lambda_);
}
