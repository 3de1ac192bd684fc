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
 * -1, one at the same time, within the round-off of estimator.same_sample_time, replaces it) and leaves the state vector at the zeros of the
 * reset (forces, status, derivative estimates). No generated equation, no observer, no reconstruction.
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
    memset(&core->state, 0, sizeof core->state);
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

double estimator_levant_bound(double alpha, double lambda_)
{
    (void)lambda_;  /* only the log at initialisation asks */
    return alpha;
}

double estimator_static_roll_damping_ratio(const VehicleParameters *vehicle)
{
    (void)vehicle;  /* only the log at initialisation asks */
    return 0.0;
}

int estimator_has_sample_at(const EstimatorCore *core, double t)
{
    /* the tolerance of estimator.same_sample_time, which the real core's generated C computes */
    return core->state.taken != 0.0 && fabs(t - core->state.t_last) <= 1e-9 + 1e-12 * fabs(t);
}

int estimator_update(EstimatorCore *core, double t, const double inputs[INPUT_COUNT])
{
    (void)inputs;
    if (!estimator_has_sample_at(core, t) && core->state.taken != 0.0 && t < core->state.t_last)
        return -1;
    core->state.taken = 1.0;
    core->state.t_last = t;
    return 0;
}
