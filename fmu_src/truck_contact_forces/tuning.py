"""The estimator's tuning constants: every number it is tuned by that is not an FMU parameter.

One constant a line: `NAME = value  # unit, what it sets (its origin: the section of docs/method.md,
"design notes" for docs/design-notes.md)`. docs/method.md section 6.5 tables them; the native FMU's
generated `estimator_state.h` lists each as `#define TUNING_<NAME>` with this comment (the generated
equations use the values as literals). The physical constants and the plausibility limits are the
contract's (`truck_contract.constants`, `truck_contract.signals`).
"""

# Super-twisting gains from the signal bounds
LEVANT_ALPHA = 1.1  # -, alpha = 1.1 L (Levant's rule, 4.4; Levant 1998, 2003)
LEVANT_LAMBDA = 1.5  # -, lambda = 1.5 sqrt(L) (Levant's rule, 4.4)

# Kalman differentiator of the yaw rate and the held-frame rule
HOLD_TOLERANCE = 1e-9  # s, a value repeated up to this beyond hold_max is still held (round-off of summed steps, 4.5)
INITIAL_DERIVATIVE_VARIANCE = 1.0  # (unit of x / s)^2, p11 of the Kalman differentiator at the first sample (4.5)
INITIAL_RATE_VARIANCE = 10.0  # (unit of x / s^2)^2, p22 of the Kalman differentiator at the first sample (4.5)

# Single-track yaw model
RELAXATION_RADII = 2.0  # -, the relaxed slip lags over this many mean wheel radii (measured, 4.6, design notes 4.6)
YAW_MODEL_MIN_SPEED = 5.0  # m/s, below it the single-track relation is not measured (noise of L r / v ~ 1/v, 4.6)
# Start variances of dr/dt [(rad/s2)^2], d2r/dt2 [(rad/s3)^2] (as section 4.5's), w_kinematic, w_relaxed [(1/s2)^2],
# w_a_y [(rad/m)^2] and b [(rad/s2)^2]: wide against the weights learnt on both trucks (0-3, 8-17 and 0.01-0.03)
# and the 0.11 rad/s2 of a 0.5 deg steering offset.
YAW_MODEL_INITIAL_VARIANCES = (INITIAL_DERIVATIVE_VARIANCE, INITIAL_RATE_VARIANCE,
                               100.0, 100.0, 1.0, 0.1)  # start variances of the yaw filter's x[1:] (4.6)

# Wheel and tyre model
TYRE_MODEL_MIN_SPEED = 1.0  # m/s, the tyre model's damping v / sigma at least at this speed (defined at standstill, 4.7)
INITIAL_FORCE_SHARE = 0.1  # -, 1 sigma of F at the first sample, per axle load (4.7)
INITIAL_FORCE_RATE = 10.0  # 1/s, 1 sigma of dF/dt at the first sample, per axle load (4.7)
INITIAL_OFFSET_SHARE = 0.01  # -, 1 sigma of the offset b at the first sample, per axle load (4.7)
MIN_LOAD_SHARE = 0.1  # -, the wheel filters' dynamic axle load at least this share of the static one (4.8)
MODEL_FIT_WINDOW = 0.2  # s, the wheel filters' check of their own innovations averages over this (10 frames of 20 ms, 4.7)

# Payload adaptation: plausibility guards
MASS_RANGE = (0.2, 5.0)  # -, admissible m_est / m (plausibility guard, 5.5)
OFFSET_LIMIT = 0.5  # -, |payload offset s| at most this share of the wheelbase (plausibility guard, 5.5)
INERTIA_FLOOR = 0.1  # -, I_z_est at least this share of I_z (plausibility guard, 5.5)

# Spring forces between their frames and the suspension's motion
OUTLIER_LOAD_SHARE = 1.0  # -, a frame this many axle loads off its prediction is an outlier (5.6)
ROLL_GAIN_SCALE = 2.0  # -, start standard deviation of the roll gain G in W_roll / g (5.6)
MODE_INPUT_ERROR = 0.3  # -, a suspension mode's error per unit of its input acceleration (measured, 5.6, design notes 5.6)
FORCE_ROLL_INPUT_ERROR = 0.01  # -, the same for the roll modes that give the spring forces (measured, 5.7, design notes 5.7)
FORCE_ROLL_LATERAL_ERROR = 0.3  # -, their error per unit of the body's roll acceleration with a_y (measured, 5.7)
MEAN_SQUARE_TIME = 1.0  # s, time constant of the running mean squares of a mode's input and of b (5.6, 5.7)
MODE_START_DEVIATION = 1e-3  # m or rad, 1 sigma of a relative deflection at the first sample (5.6)
ROLL_COUPLING = 0.7  # -, share of the other axle's roll mode in the roll an axle's mode sees (heuristic, 5.7)

# Lateral forces following their load
START_RATE_DEVIATION = 1.0  # 1/s, 1 sigma of dmu/dt at the first sample (5.8)
BALANCE_FIT_WINDOW = 2.0  # s, the lateral filters' check of the balance averages its innovations over this (5.8)
