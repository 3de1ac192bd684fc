/*
 * estimator_core.h: the contact-force estimator in C99, no FMI (docs/method.md sections 4 and 5).
 *
 * A line-by-line port of the Python core (fmu_src/truck_contact_forces: observers.py, yaw_model.py, wheel_model.py,
 * reconstruction.py, springs.py, payload.py, lateral_filter.py, estimator.py) with the same operations in the same
 * order, so that on the same platform, compiled with -ffp-contract=off and without fast-math, every output is
 * bitwise equal to the Python core's. No allocation, no global state: an `EstimatorCore` is a
 * plain struct that may be copied (a snapshot) and compared byte for byte.
 *
 * Sample semantics (estimator.py): a sample at a later time advances the observers by the
 * elapsed time; a sample at the same time (within round-off) replaces the previous one; a
 * sample with a non-finite or implausible input is skipped and the forces are held.
 */
#ifndef ESTIMATOR_CORE_H
#define ESTIMATOR_CORE_H

#include "model_parameters.h"

#define CHANNEL_COUNT 3  /* the measured velocities [yaw_rate, omega_f, omega_r] */

/* yaw_model.py SingleTrackYawFilter (section 4.6): x = (r, dr/dt, d2r/dt2, w_kinematic, w_relaxed, w_a_y, b). */
typedef struct {
    int initialised;
    double x[YAW_STATE_COUNT];
    double p[YAW_STATE_COUNT * YAW_STATE_COUNT];  /* covariance, full and symmetric, row by row */
    double last;       /* last new yaw rate [rad/s] */
    double held_time;  /* s since the last new yaw rate */
    double relaxed;    /* the relaxed slip-angle difference [rad] */
    int model_started; /* 0 below YAW_MODEL_MIN_SPEED */
} YawFilterState;

/* wheel_model.py WheelTyreFilter (section 4.7): x = (omega [rad/s], F [N], dF/dt [N/s], offset b [N]). */
typedef struct {
    int initialised;
    double x[WHEEL_STATE_COUNT];
    double p[WHEEL_STATE_COUNT * WHEEL_STATE_COUNT];  /* covariance, full and symmetric, row by row */
    double last;       /* last new wheel speed [rad/s] */
    double held_time;  /* s since the last new wheel speed */
    double last_load;  /* N, the axle load of the last step (section 4.8) */
} WheelFilterState;

/* The observer state of observers.py (_SlidingModeObserver and both subclasses), per channel. */
typedef struct {
    int initialised;
    double x_last[CHANNEL_COUNT];        /* last measurement */
    double f_last[CHANNEL_COUNT];        /* known input at the last sample */
    double x_hat[CHANNEL_COUNT];         /* estimate of x */
    double derivative[CHANNEL_COUNT];    /* estimate of dx/dt */
    int sliding[CHANNEL_COUNT];          /* on the sliding surface after the last step */
    double unknown_part[CHANNEL_COUNT];  /* derivative - f_known, before the lead */
    double h_last;                       /* length of the last step [s] */
    double switching[CHANNEL_COUNT];           /* first order: K sign(e) */
    double switching_filtered[CHANNEL_COUNT];  /* first order: after the tau_eq filter */
    double z[CHANNEL_COUNT];             /* super-twisting: estimate of dx/dt or of its unknown part */
    YawFilterState yaw;  /* observer 4: the Kalman filter of the yaw rate (section 4.6) */
    WheelFilterState wheel[2];  /* observer 4: the wheel and tyre filters, front and rear (section 4.7) */
} ObserverState;

/* springs.py BodyRollModel (section 5.6): the body's roll mode driven by a_y. */
typedef struct {
    int initialised;
    double y;         /* m/s2, a_y through the roll mode */
    double rate;      /* m/s3, dy/dt */
    double a_y_last;  /* m/s2, a_y of the sample before */
} BodyRollState;

/* springs.py SuspensionModeFilter (section 5.6): x = (e, de/dt, c0, c1, c2), a relative deflection driven by an
 * axle accelerometer through the body's mode and three states of the subclass's model. */
typedef struct {
    int initialised;
    double x[5];
    double p[15];       /* covariance, upper entries row by row */
    double last;        /* last new measurement [N] */
    double held_time;   /* s since the last new measurement */
    int after_outlier;  /* the last new measurement was an outlier */
    double input_last;  /* the axle's acceleration at the sample before */
    double mean_square; /* running mean square of that acceleration */
    double unmodelled_mean_square; /* running mean square of what the mode does not take as input */
} ModeFilterState;

/* springs.py SpringForceTracker (section 5.6): per axle, the sum and the difference of its spring forces. */
typedef struct {
    ModeFilterState sum[2];         /* SpringSumFilter: F_s_l + F_s_r [N], c = (S_b, dS_b/dt, d2S_b/dt2) */
    ModeFilterState difference[2];  /* SpringDifferenceFilter: c = (G [N/(m/s2)], r [N], dr/dt [N/s]) on y */
    ModeFilterState body_difference[2];  /* the same, following the frames: the body's roll acceleration */
    BodyRollState roll;             /* the regressor y of all four difference filters */
} SpringTrackerState;

/* lateral_filter.py LateralForceFilter (section 5.8): one axle's force-to-load ratio mu = F_y / F_z and its rate. */
typedef struct {
    int initialised;
    double ratio;  /* -, mu */
    double rate;   /* 1/s, dmu/dt */
    double p[3];   /* covariance, upper entries row by row (P00, P01, P11) */
} LateralFilterState;

/* payload.py PayloadAdaptation: the body parameters the reconstruction uses (section 5.5). */
typedef struct {
    double m, l_f, l_r, I_z;   /* kg, m, m, kg.m2 */
    double spring_front;       /* N, averaged front spring forces */
    double spring_rear;        /* N, rear */
    double averaged_time;      /* s, steady driving averaged so far */
} PayloadState;

/* What estimator.py keeps between samples (its _snapshot). */
typedef struct {
    ObserverState observer;
    PayloadState payload;
    SpringTrackerState springs;
    LateralFilterState lateral[2];  /* the lateral force filters, front and rear (section 5.8) */
    int has_t_last;
    double t_last;        /* time of the last sample [s] */
    int has_t_observed;
    double t_observed;    /* time of the last sample fed to the observers [s] */
    double forces[FORCE_COUNT];  /* [N], order of the FORCE_ indices */
    int status;           /* STATUS_ bits */
    unsigned bad_inputs;  /* bit i set: input i was bad in the last sample */
} EstimatorState;

/* springs.py SpringForceTracker.roll_reference (section 5.5): what the body's roll frequency takes from the
 * parameters; `valid` 0 when their roll frequency or roll margin is not positive (the frequency then kept). */
typedef struct {
    double statics[2];       /* N, the parameters' static spring loads, front and rear (static_spring_loads) */
    double margin;           /* N.m/rad, K - m_s g h_s at the static spring loads */
    double inertia;          /* kg.m2, the roll inertia the parameters' frequency implies */
    double gyration_square;  /* m2, I_xx / m_s */
    int valid;
} RollReference;

/* The constants of one axle's wheel and tyre filter (wheel_model.py wheel_constants). */
typedef struct {
    double r_w;                          /* m */
    double inverse_inertia;              /* 1 / I_w [1/(kg.m2)] */
    double inverse_radius;               /* 1 / r_w [1/m] */
    double inertia_over_radius_squared;  /* I_w / r_w^2 [kg] */
    double stiffness_per_load;           /* c r_w^2 / (sigma I_w) [1/(N.s2)] */
    double inverse_sigma;                /* 1 / sigma [1/m] */
    double half_radius_over_inertia;     /* r_w / (2 I_w) [1/(kg.m)] */
} WheelAxle;

typedef struct {
    VehicleParameters vehicle;   /* h_rc_f, h_rc_r resolved (not negative) */
    ObserverSettings settings;
    RollReference roll_reference;  /* from the vehicle parameters, set by estimator_init */
    WheelAxle wheels[2];           /* the wheel filters' constants, front and rear, set by estimator_init */
    EstimatorState now;
    EstimatorState before_last_sample;  /* rollback point of a same-time sample */
} EstimatorCore;

/* Set up `core` for the given (valid) parameters and reset it. */
void estimator_init(EstimatorCore *core, const VehicleParameters *vehicle, const ObserverSettings *settings);

/* The super-twisting gains in use per channel (ObserverSettings.alpha, .lambda_): a gain of 0 is
 * derived from its bound L by Levant's rule (section 4.4). */
void estimator_super_twisting_gains(const ObserverSettings *settings, double alpha[CHANNEL_COUNT],
                                    double lambda_[CHANNEL_COUNT]);

/* springs.py static_roll_damping_ratio: the body's roll damping ratio [-] at the parameters' static
 * spring loads (section 5.6). */
double estimator_static_roll_damping_ratio(const VehicleParameters *vehicle);

/* springs.py SpringForceTracker.roll_reference: the parameters' part of the body's roll frequency (section 5.5),
 * padding zeroed, so that a core's copy compares byte for byte. */
void estimator_roll_reference(const VehicleParameters *vehicle, RollReference *reference);

/* wheel_model.py WheelTyreFilter.constants of the front and rear axles (section 4.7), from the parameters. */
void estimator_wheel_constants(const VehicleParameters *vehicle, WheelAxle wheels[2]);

/* Back to the state before the first sample. */
void estimator_reset(EstimatorCore *core);

/* True if the last sample was taken at t [s], up to round-off of accumulated time. */
int estimator_has_sample_at(const EstimatorCore *core, double t);

/* Process one sample (INPUT_COUNT values, order of the INPUT_ indices) taken at t [s].
 * Returns 0, or -1 (nothing changed) if t is before the last sample. The forces are in
 * core->now.forces, the status in core->now.status, the derivative estimates in
 * core->now.observer.derivative, the adapted body parameters in core->now.payload. */
int estimator_update(EstimatorCore *core, double t, const double inputs[INPUT_COUNT]);

#endif
