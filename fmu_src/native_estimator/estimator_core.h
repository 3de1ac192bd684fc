/*
 * estimator_core.h: the driver of the contact-force estimator in C99, no FMI (docs/method.md sections 4 and 5).
 *
 * The estimator's equations are not written here: they are C generated at build time from the Python
 * source (fmu_src/truck_contact_forces/estimator.py and the filters it steps) by fmu_build/equations.py
 * into estimator_equations.h, over one flat state vector whose layout (X_LENGTH, X_FORCES, ...) comes
 * with them. This driver keeps that vector, the copy of it before the last sample (a sample at the same
 * time replaces the last one), and runs the sliding-mode observer's sub-step loop, whose count is a
 * parameter. One generated step serves every setting: each choice computes only the side it takes
 * (fmu_build/sx_c.py). No allocation, no global state: an `EstimatorCore` is a plain struct of doubles after the
 * parameters, that may be copied (a snapshot) and compared byte for byte.
 */
#ifndef ESTIMATOR_CORE_H
#define ESTIMATOR_CORE_H

#include "model_parameters.h"
#include "estimator_state.h"  /* the state vector's layout, generated (fmu_build/equations.py) */

#define CHANNEL_COUNT 3  /* the measured velocities [yaw_rate, omega_f, omega_r] */

/* What ContactForceEstimator.get_state (estimator.py) holds, in its order: whether a sample was taken, its
 * time [s], the state after it and the state before it. */
typedef struct {
    double taken;
    double t_last;
    double x[X_LENGTH];
    double before[X_LENGTH];
} EstimatorState;

typedef struct {
    VehicleParameters vehicle;   /* h_rc_f, h_rc_r resolved (not negative) */
    ObserverSettings settings;
    double constants[C_LENGTH];  /* estimator_constants of the parameters */
    EstimatorState state;
} EstimatorCore;

/* Set up `core` for the given (valid) parameters and reset it. */
void estimator_init(EstimatorCore *core, const VehicleParameters *vehicle, const ObserverSettings *settings);

/* The super-twisting gains in use per channel (settings.py super_twisting_gains): a gain of 0 is
 * derived from its bound L by Levant's rule (section 4.4). */
void estimator_super_twisting_gains(const ObserverSettings *settings, double alpha[CHANNEL_COUNT],
                                    double lambda_[CHANNEL_COUNT]);

/* settings.py levant_bound: the largest bound L [rad/s3] of |d2x/dt2| that the gains alpha [rad/s3] and
 * lambda [(rad/s)^(1/2)/s] satisfy Levant's condition for (section 4.2). */
double estimator_levant_bound(double alpha, double lambda_);

/* springs.py static_roll_damping_ratio: the body's roll damping ratio [-] at the parameters' static
 * spring loads (section 5.6). */
double estimator_static_roll_damping_ratio(const VehicleParameters *vehicle);

/* Back to the state before the first sample. */
void estimator_reset(EstimatorCore *core);

/* True if the last sample was taken at t [s], up to round-off of accumulated time. */
int estimator_has_sample_at(const EstimatorCore *core, double t);

/* Process one sample (INPUT_COUNT values, order of the INPUT_ indices) taken at t [s].
 * Returns 0, or -1 (nothing changed) if t is before the last sample. The forces are at
 * core->state.x[X_FORCES], the status at X_STATUS, the derivative estimates at X_DERIVATIVE, the
 * adapted body parameters at X_PAYLOAD_M, X_PAYLOAD_L_F, X_PAYLOAD_I_Z. */
int estimator_update(EstimatorCore *core, double t, const double inputs[INPUT_COUNT]);

#endif
