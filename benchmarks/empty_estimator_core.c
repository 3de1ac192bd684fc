/*
 * empty_estimator_core.c: the API of fmu_src/native_estimator/estimator_core.h without its numerics.
 *
 * Benchmark baseline (benchmarks/step_cost.py): compiled with fmi2_estimator.c in place of
 * estimator_core.c, it makes an "empty" native FMU with the estimator's 16 inputs, 8 force
 * outputs, derivative estimates, status and parameters, the same FMI layer and the same build,
 * so that the cost of a communication step of ContactForceEstimatorNative.fmu can be compared
 * with the cost of the FMI layer and the host alone.
 *
 * estimator_init copies the parameters and resets; estimator_update only records the sample time
 * (with the sample semantics the FMI layer relies on: a sample before the last one is refused with
 * -1, one at the same time replaces it) and sets the forces and the status to 0 (the derivative
 * estimates stay at the 0 of the reset). No observer, no reconstruction.
 */
#include <math.h>
#include <string.h>

#include "estimator_core.h"

void estimator_init(EstimatorCore *core, const VehicleParameters *vehicle, const ObserverSettings *settings)
{
    memset(core, 0, sizeof *core);
    core->vehicle = *vehicle;
    core->settings = *settings;
    estimator_reset(core);
}

void estimator_reset(EstimatorCore *core)
{
    memset(&core->now, 0, sizeof core->now);
    memcpy(&core->before_last_sample, &core->now, sizeof core->now);
}

void estimator_super_twisting_gains(const ObserverSettings *settings, double alpha[CHANNEL_COUNT],
                                    double lambda_[CHANNEL_COUNT])
{
    /* only the log at initialisation asks: the gains as given, no rule */
    alpha[0] = settings->alpha_r;
    alpha[1] = settings->alpha_wf;
    alpha[2] = settings->alpha_wr;
    lambda_[0] = settings->lambda_r;
    lambda_[1] = settings->lambda_wf;
    lambda_[2] = settings->lambda_wr;
}

double estimator_static_roll_damping_ratio(const VehicleParameters *vehicle)
{
    (void)vehicle;  /* only the log at initialisation asks */
    return 0.0;
}

void estimator_roll_reference(const VehicleParameters *vehicle, RollReference *reference)
{
    (void)vehicle;  /* only a restored state's check asks: estimator_init leaves it zero, so is it */
    memset(reference, 0, sizeof *reference);
}

void estimator_wheel_constants(const VehicleParameters *vehicle, WheelAxle wheels[2])
{
    (void)vehicle;  /* only a restored state's check asks: estimator_init leaves them zero, so are they */
    memset(wheels, 0, 2 * sizeof *wheels);
}

int estimator_has_sample_at(const EstimatorCore *core, double t)
{
    return core->now.has_t_last && fabs(t - core->now.t_last) <= (1e-9 + (1e-12 * fabs(t)));
}

int estimator_update(EstimatorCore *core, double t, const double inputs[INPUT_COUNT])
{
    int i;
    (void)inputs;
    if (!estimator_has_sample_at(core, t) && core->now.has_t_last && t < core->now.t_last)
        return -1;
    core->now.has_t_last = 1;
    core->now.t_last = t;
    for (i = 0; i < FORCE_COUNT; ++i)
        core->now.forces[i] = 0.0;
    core->now.status = 0;
    return 0;
}
