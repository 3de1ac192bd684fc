"""Spring forces between their CAN frames, docs/method.md sections 5.6 and 5.7. No FMI.

The bellow pressures come every 100 ms (ASC4) with about 1 kPa of noise; the estimator runs
at the communication step (10 ms). A held frame is 100 ms old at its end, and the vertical
forces take each axle's spring-force difference times (1 + q), q the anti-roll bar's share of
the roll stiffness (7.7 on the road truck's front axle), so both its age and its noise reach
the wheel loads amplified. Per axle, the sum and the difference of the two spring forces are
tracked separately, each by a `SuspensionModeFilter` (section 5.7): the springs' stiffness times
the axle's heave or roll against the body, which the axle accelerometer drives through the
body's mode on its springs, plus what the body's own motion puts on them (section 5.6):

- the sum S = F_s_l + F_s_r (`SpringSumFilter`): K e + S_b, S_b with the constant-jerk model of
  section 4.5, whose prediction carries it forward between frames; intensity q_F_s_sum W^2, W the
  axle's load as the payload adaptation weighs it (section 5.5), noise sqrt(2) noise_F_s;
- the difference D = F_s_l - F_s_r (`SpringDifferenceFilter`): kappa e + G y + r, the roll moment
  the springs carry following the lateral acceleration (10 ms, little noise) through the body's
  roll mode (`BodyRollModel`: y is a_y through a lightly damped second-order lag at the vehicle's
  `body_roll_frequency`), with a gain G and a remainder r that the filter learns from the
  frames; the two axles' roll modes coupled through the body (`ROLL_COUPLING`). Two of them per
  axle: one trusts the axle's measured roll between frames (`FORCE_ROLL_INPUT_ERROR`) and gives the
  spring forces and dampers, the other follows the frames more closely (`MODE_INPUT_ERROR`) and gives
  the body's roll acceleration (section 5.7).

Each filter measures only on a new frame (a value repeated within `hold_max` is a held frame),
and a frame further from its prediction than the axle's load (`OUTLIER_LOAD_SHARE` times) is an
outlier, only predicted over, unless the frame before was one too (two in a row are a real
change): one corrupted reading does not spoil the forces that follow.
The forces given back are (S + D) / 2 and (S - D) / 2, with the dampers' forces (tau_d times the
springs' rate, section 3.2) and the body's roll acceleration (section 5.2) the same states give.
"""

from __future__ import annotations

import math
import operator

from truck_contract.constants import GRAVITY
from truck_contract.vehicle import VehicleParameters

from .observers import is_held_frame, is_outlier
from .payload import INERTIA_FLOOR, static_spring_loads

OUTLIER_LOAD_SHARE = 1.0   # -, a frame this many axle loads off its prediction is an outlier (5.6)
ROLL_GAIN_SCALE = 2.0      # -, start standard deviation of the roll gain G in W_roll / g (5.6)
MODE_INPUT_ERROR = 0.3     # -, a suspension mode's error as a share of its input acceleration (5.6)
FORCE_ROLL_INPUT_ERROR = 0.01  # -, the same for the roll modes that give the spring forces (5.7)
FORCE_ROLL_LATERAL_ERROR = 0.3  # -, their error as a share of the body's roll acceleration with a_y (5.7)
MEAN_SQUARE_TIME = 1.0     # s, time constant of the running mean squares of a mode's input and of b (5.6, 5.7)
MODE_START_DEVIATION = 1e-3  # m or rad, 1 sigma of a relative deflection at the first sample (5.6)
ROLL_COUPLING = 0.7        # -, the share of the other axle's roll mode in the body's roll an axle's mode sees (5.7)


def body_roll_damping_ratio(vehicle: VehicleParameters, spring_loads, damper_time_constants,
                            frequency: float | None = None) -> float:
    """Damping ratio [-] of the sprung body's roll mode (section 5.6): zeta = pi f C / K with f the
    roll frequency [Hz] (`frequency`, by default the `body_roll_frequency`) and C / K [s] the roll damping
    over the roll stiffness,
    sum tau_d S l_s^2 / sum (1 + q) S l_s^2 over the axles: the spring loads S (front, rear) [N]
    stand for the spring rates (air springs levelled to their load), tau_d (front, rear) [s] are
    the damper time constants at those loads; 0 without dampers or loads."""
    weights = [max(load, 0.0) * l_s * l_s for load, l_s in zip(spring_loads, (vehicle.l_s_f, vehicle.l_s_r))]
    damping = damper_time_constants[0] * weights[0] + damper_time_constants[1] * weights[1]
    stiffness = ((1.0 + vehicle.roll_stiffness_ratio_f) * weights[0]
                 + (1.0 + vehicle.roll_stiffness_ratio_r) * weights[1])
    frequency = vehicle.body_roll_frequency if frequency is None else frequency
    return math.pi * frequency * damping / stiffness if stiffness > 0.0 else 0.0


def static_roll_damping_ratio(vehicle: VehicleParameters) -> float:
    """The body's roll damping ratio [-] at the parameters' static spring loads, where the damper
    time constants are the parameters' (what the FMUs' start-up log states)."""
    return body_roll_damping_ratio(vehicle, static_spring_loads(vehicle),
                                   (vehicle.damper_time_constant_f, vehicle.damper_time_constant_r))


class BodyRollModel:
    """The body's roll mode driven by the lateral acceleration (section 5.6): y [m/s2] with
    d2y/dt2 = w^2 (a_y - y) - 2 zeta w dy/dt, w = 2 pi f, static gain 1, so that the spring-force
    difference is D = G y + r. Trapezoidal rule (Tustin) with a_y linear over the step, in closed
    form: stable for any step. f = 0: no roll mode, y = a_y and dy/dt = 0 (the regression on a_y).
    Start: y = a_y, dy/dt = 0."""

    def __init__(self, frequency: float) -> None:
        """frequency f [Hz]."""
        self.omega = 2.0 * math.pi * frequency  # rad/s
        self.reset()

    def reset(self) -> None:
        self.initialised, self.y, self.rate, self.a_y_last = False, 0.0, 0.0, 0.0

    def get_state(self) -> tuple:
        return self.initialised, self.y, self.rate, self.a_y_last

    def set_state(self, state: tuple) -> None:
        self.initialised, self.y, self.rate, self.a_y_last = state

    def step(self, h: float, a_y: float, damping_ratio: float) -> tuple[float, float]:
        """a_y [m/s2] sampled h [s] after the previous sample, with the damping ratio zeta [-] over
        the step; returns (y [m/s2], dy/dt [m/s3])."""
        if self.omega == 0.0:
            return a_y, 0.0
        if not self.initialised:
            self.initialised, self.y, self.rate = True, a_y, 0.0
        elif h > 0.0:
            # (I - h A / 2) x_new = (I + h A / 2) x + h B (a_y_last + a_y) / 2, A = [[0, 1], [-w^2, -2 zeta w]]
            w2, half = self.omega * self.omega, 0.5 * h
            damping = h * damping_ratio * self.omega  # h zeta w
            r0 = self.y + half * self.rate
            r1 = ((self.rate - damping * self.rate) - half * w2 * self.y) + h * w2 * (0.5 * (self.a_y_last + a_y))
            det = (1.0 + damping) + half * half * w2
            self.y, self.rate = ((1.0 + damping) * r0 + half * r1) / det, (r1 - half * w2 * r0) / det
        self.a_y_last = a_y
        return self.y, self.rate

    def acceleration(self, a_y: float, damping_ratio: float) -> float:
        """d2y/dt2 [m/s4] at the current state and the sample's a_y [m/s2] with the damping ratio zeta [-]:
        w^2 (a_y - y) - 2 zeta w dy/dt; 0 without the roll mode (f = 0)."""
        if self.omega == 0.0:
            return 0.0
        return (self.omega * self.omega) * (a_y - self.y) - ((2.0 * damping_ratio) * self.omega) * self.rate


def oscillator_step(h: float, omega: float, zeta: float) -> tuple[float, float, float, float, float, float]:
    """One step h [s] of the trapezoidal rule (Tustin) for x'' = a - w^2 x - 2 zeta w x', section 5.6:
    (x, x') becomes M (x, x') + g a_mean with a_mean the input's mean over the step. Returns (m00, m01, m10,
    m11, g0, g1) [-, s, 1/s, -, s2, s]. Closed form of (I - h A / 2)^-1 (I + h A / 2), A = [[0, 1], [-w^2,
    -2 zeta w]]: stable for any step."""
    half, w2 = 0.5 * h, omega * omega
    damping = h * zeta * omega  # h zeta w
    inverse = 1.0 / ((1.0 + damping) + half * half * w2)  # 1 / det
    m01 = h * inverse
    return (((1.0 + damping) - half * half * w2) * inverse, m01, -(h * w2) * inverse,
            ((1.0 - damping) - half * half * w2) * inverse, (half * h) * inverse, m01)


class SuspensionModeFilter:
    """Kalman filter of one axle's spring-force sum or difference on its suspension's motion (section 5.6).

    States x = (e, de/dt, c0, c1, c2): e [m or rad] the relative deflection (axle minus body) that the axle
    accelerometers drive through the body's mode,

        d2e/dt2 = a - w^2 e - 2 zeta w de/dt + noise,

    a [m/s2 or rad/s2] the axle's measured heave or roll acceleration, w [rad/s] and zeta [-] the body's mode
    on the springs; and three states c the measurement takes beside `stiffness` e, which the subclass
    defines with their transition `Fe` = [[1, fa, fb], [0, 1, fc], [0, 0, 1]] and process noise. The
    measurement is z = k e + u0 c0 + u1 c1 (k [N/m or N/rad] the springs' stiffness, (u0, u1) the
    subclass's regressors), on new frames only (`is_held_frame`), an outlier (`is_outlier`) only predicted
    over. The mode's noise intensity is (eps_a^2 <a^2> + eps_b^2 <b^2>) / w [unit^2/s3], <.> the running
    mean square over MEAN_SQUARE_TIME: a model error in proportion to what drives the mode (eps_a
    `input_error`) and to an acceleration b [unit/s2] the mode does not take as input (eps_b
    `unmodelled_error`; the body's roll with a_y for a roll mode, section 5.7), nothing on a smooth road
    driven straight. With w = 0 or k = 0 the mode is off (e = 0) and the filter is the subclass's model of z.
    P is held as its 15 upper entries row by row; scalar arithmetic, in the order the C port repeats
    (estimator_core.c mode_filter_step).
    """

    _STATE = ("initialised", "x", "P", "last_measurement", "held_time", "after_outlier", "input_last", "mean_square",
              "unmodelled_mean_square")
    # get_state runs at every sample for the six filters (the estimator's rollback point): one C-level call.
    # Built from this class's _STATE: a subclass that extended _STATE would have to build its own.
    _state_getter = operator.attrgetter(*_STATE)

    def __init__(self, noise: float, hold_max: float, input_error: float = MODE_INPUT_ERROR,
                 unmodelled_error: float = 0.0) -> None:
        """noise [N]: of z, 1 sigma; hold_max [s] as section 4.5; input_error, unmodelled_error [-]: eps_a and
        eps_b of the mode's noise. The load-dependent values (`extras_start`, `outlier_limit` and the
        subclass's intensities) are set before each step."""
        self.noise, self.hold_max = noise, hold_max
        self.input_error, self.unmodelled_error = input_error, unmodelled_error
        self.outlier_limit = math.inf
        self.extras_start = (0.0, 0.0, 0.0)  # variances of c0, c1, c2 at the first sample
        self.reset()

    def reset(self) -> None:
        self.initialised = False
        self.x = (0.0,) * 5
        self.P = (0.0,) * 15
        self.last_measurement, self.held_time, self.after_outlier = 0.0, 0.0, False
        self.input_last, self.mean_square, self.unmodelled_mean_square = 0.0, 0.0, 0.0

    def get_state(self) -> tuple:
        return self._state_getter(self)

    def set_state(self, state: tuple) -> None:
        for name, value in zip(self._STATE, state):
            setattr(self, name, value)

    def value(self, stiffness: float, regressors: tuple[float, float]) -> float:
        """k e + u0 c0 + u1 c1 [N] at the current states."""
        x = self.x
        return (stiffness * x[0] + regressors[0] * x[2]) + regressors[1] * x[3]

    def _start(self, z: float) -> tuple[float, float, float]:
        """c at the first sample z (the subclass's)."""
        raise NotImplementedError

    def _extras(self, h: float) -> tuple[tuple[float, float, float], tuple[float, ...]]:
        """(fa, fb, fc) of Fe and the six upper entries of the c states' process noise over h (the subclass's)."""
        raise NotImplementedError

    def step(self, h: float, z: float, a: float, stiffness: float, omega: float, zeta: float,
             regressors: tuple[float, float], unmodelled: float = 0.0) -> float:
        """The measurement z [N] and the axle's acceleration a sampled h [s] after the previous sample, with the
        springs' stiffness k, the mode's w [rad/s] and zeta [-], the regressors (u0, u1) and the acceleration b
        the mode does not take as input (`unmodelled`) of this sample; returns k e + u0 c0 + u1 c1 [N] after the
        step."""
        r = self.noise * self.noise
        if not self.initialised:
            self.initialised = True
            start = self._start(z)
            self.x = (0.0, 0.0) + start
            rate_deviation = MODE_START_DEVIATION * omega
            v0, v1, v2 = self.extras_start
            self.P = (MODE_START_DEVIATION * MODE_START_DEVIATION, 0.0, 0.0, 0.0, 0.0,
                      rate_deviation * rate_deviation, 0.0, 0.0, 0.0,
                      v0, 0.0, 0.0, v1, 0.0, v2)
            self.last_measurement, self.held_time, self.after_outlier = z, 0.0, False
            self.input_last, self.mean_square, self.unmodelled_mean_square = a, a * a, unmodelled * unmodelled
            return self.value(stiffness, regressors)
        if h > 0.0:
            e, rate, c0, c1, c2 = self.x
            (p00, p01, p02, p03, p04, p11, p12, p13, p14, p22, p23, p24, p33, p34, p44) = self.P
            weight = h / (MEAN_SQUARE_TIME + h)
            self.mean_square = self.mean_square + (a * a - self.mean_square) * weight
            self.unmodelled_mean_square = self.unmodelled_mean_square + (
                unmodelled * unmodelled - self.unmodelled_mean_square) * weight
            if omega > 0.0 and stiffness != 0.0:
                # the mode: (e, de/dt) = M (e, de/dt) + g a_mean; P11 = M P11 M^T + Q11, P12 = M P12 (below Fe^T)
                m00, m01, m10, m11, g0, g1 = oscillator_step(h, omega, zeta)
                a_mean = 0.5 * (self.input_last + a)
                e, rate = (m00 * e + m01 * rate) + g0 * a_mean, (m10 * e + m11 * rate) + g1 * a_mean
                q = ((self.input_error * self.input_error) * self.mean_square
                     + (self.unmodelled_error * self.unmodelled_error) * self.unmodelled_mean_square) / omega
                a00, a01 = m00 * p00 + m01 * p01, m00 * p01 + m01 * p11
                a10, a11 = m10 * p00 + m11 * p01, m10 * p01 + m11 * p11
                h2 = h * h
                p00 = (a00 * m00 + a01 * m01) + q * (h2 * h / 3.0)
                p01 = (a00 * m10 + a01 * m11) + q * (h2 / 2.0)
                p11 = (a10 * m10 + a11 * m11) + q * h
                p02, p03, p04, p12, p13, p14 = (m00 * p02 + m01 * p12, m00 * p03 + m01 * p13, m00 * p04 + m01 * p14,
                                                m10 * p02 + m11 * p12, m10 * p03 + m11 * p13, m10 * p04 + m11 * p14)
            (fa, fb, fc), (q22, q23, q24, q33, q34, q44) = self._extras(h)
            # the c states: c = Fe c; P12 = P12 Fe^T; P22 = Fe P22 Fe^T + Q22
            c0, c1 = (c0 + fa * c1) + fb * c2, c1 + fc * c2
            p02, p03 = (p02 + fa * p03) + fb * p04, p03 + fc * p04
            p12, p13 = (p12 + fa * p13) + fb * p14, p13 + fc * p14
            b22, b23, b24 = (p22 + fa * p23) + fb * p24, (p23 + fa * p33) + fb * p34, (p24 + fa * p34) + fb * p44
            b33, b34 = p33 + fc * p34, p34 + fc * p44
            p22 = ((b22 + fa * b23) + fb * b24) + q22
            p23 = (b23 + fc * b24) + q23
            p24 = b24 + q24
            p33 = (b33 + fc * b34) + q33
            p34 = b34 + q34
            p44 = p44 + q44
            self.held_time += h
            if not is_held_frame(z, self.last_measurement, self.held_time, self.hold_max):
                # update with z = k e + u0 c0 + u1 c1: n = P H^T, s = H P H^T + noise^2
                k = stiffness
                u0, u1 = regressors
                n0 = (k * p00 + u0 * p02) + u1 * p03
                n1 = (k * p01 + u0 * p12) + u1 * p13
                n2 = (k * p02 + u0 * p22) + u1 * p23
                n3 = (k * p03 + u0 * p23) + u1 * p33
                n4 = (k * p04 + u0 * p24) + u1 * p34
                s = ((k * n0 + u0 * n2) + u1 * n3) + r
                innovation = z - ((k * e + u0 * c0) + u1 * c1)
                outlier = is_outlier(innovation, self.outlier_limit, self.after_outlier)
                if not outlier:
                    # the gains k = n / s and the state's gain innovation / s: one division
                    inverse = 1.0 / s
                    g = innovation * inverse
                    e, rate, c0, c1, c2 = e + n0 * g, rate + n1 * g, c0 + n2 * g, c1 + n3 * g, c2 + n4 * g
                    # P -= k n^T
                    k0, k1, k2, k3, k4 = n0 * inverse, n1 * inverse, n2 * inverse, n3 * inverse, n4 * inverse
                    p00, p01, p02, p03, p04 = p00 - k0 * n0, p01 - k0 * n1, p02 - k0 * n2, p03 - k0 * n3, p04 - k0 * n4
                    p11, p12, p13, p14 = p11 - k1 * n1, p12 - k1 * n2, p13 - k1 * n3, p14 - k1 * n4
                    p22, p23, p24 = p22 - k2 * n2, p23 - k2 * n3, p24 - k2 * n4
                    p33, p34, p44 = p33 - k3 * n3, p34 - k3 * n4, p44 - k4 * n4
                self.last_measurement, self.held_time, self.after_outlier = z, 0.0, outlier
            self.x = (e, rate, c0, c1, c2)
            self.P = (p00, p01, p02, p03, p04, p11, p12, p13, p14, p22, p23, p24, p33, p34, p44)
        self.input_last = a
        return self.value(stiffness, regressors)


class SpringSumFilter(SuspensionModeFilter):
    """One axle's spring-force sum S = F_s_l + F_s_r [N] (section 5.6): the heave mode plus c = (S_b, dS_b/dt,
    d2S_b/dt2), what the body's own motion (pitch, the payload, a grade) puts on the springs, with white
    d3S_b/dt3 of intensity `q` [N2/s5] (section 4.5's constant-jerk model). Regressors (1, 0)."""

    REGRESSORS = (1.0, 0.0)

    def __init__(self, noise: float, hold_max: float) -> None:
        self.q = 0.0  # N2/s5, set before each step
        super().__init__(noise, hold_max)

    def _start(self, z: float) -> tuple[float, float, float]:
        return (z, 0.0, 0.0)

    def _extras(self, h: float) -> tuple[tuple[float, float, float], tuple[float, ...]]:
        h2 = h * h
        h3 = h2 * h
        q = self.q
        return ((h, 0.5 * h2, h), (q * (h3 * h2 / 20.0), q * (h2 * h2 / 8.0), q * (h3 / 6.0), q * (h3 / 3.0),
                                   q * (h2 / 2.0), q * h))


class SpringDifferenceFilter(SuspensionModeFilter):
    """One axle's spring-force difference D = F_s_l - F_s_r [N] (section 5.6): the roll mode plus
    c = (G [N/(m/s2)], r [N], dr/dt [N/s]) of D = k e + G y + r, y the `BodyRollModel`'s response to a_y; G a
    random walk of intensity `q_gain` [N2/(m/s2)2/s], r one of `q_level` [N2/s] plus the integral of dr/dt, a
    random walk of `q_rate` [N2/s3]. Regressors (y, 1)."""

    def __init__(self, noise: float, hold_max: float, input_error: float = MODE_INPUT_ERROR,
                 unmodelled_error: float = 0.0) -> None:
        self.q_gain, self.q_level, self.q_rate = 0.0, 0.0, 0.0  # set before each step
        super().__init__(noise, hold_max, input_error, unmodelled_error)

    def _start(self, z: float) -> tuple[float, float, float]:
        return (0.0, z, 0.0)

    def _extras(self, h: float) -> tuple[tuple[float, float, float], tuple[float, ...]]:
        h2 = h * h
        return ((0.0, 0.0, h), (self.q_gain * h, 0.0, 0.0, self.q_level * h + self.q_rate * (h2 * h / 3.0),
                                self.q_rate * (h2 / 2.0), self.q_rate * h))


def lateral_roll_share(difference: SpringDifferenceFilter, roll_k: float) -> float:
    """The relative roll per unit of the roll mode's y [rad/(m/s2)], G / kappa (section 5.7): the filter's gain G
    [N/(m/s2)] over the springs' roll stiffness kappa = 2 k_s l_s [N/rad]; 0 without it."""
    return difference.x[2] / roll_k if roll_k != 0.0 else 0.0


def body_roll_acceleration(difference: SpringDifferenceFilter, omega: float, zeta: float) -> float:
    """What an axle's roll mode gives the body [rad/s2] (section 5.7): w^2 e + 2 zeta w de/dt, the body's roll mode's
    w [rad/s] and zeta [-], the filter's relative roll e [rad] and its rate."""
    return omega * omega * difference.x[0] + 2.0 * zeta * omega * difference.x[1]


class SpringForceTracker:
    """The four spring forces [N] between their frames (section 5.6), per axle sum and difference, with
    the dampers' forces and the body's roll acceleration that the same states give. Each axle's difference has
    two filters of the same model (section 5.7): `differences`, which trust the measured roll of the axle between
    frames, give the spring forces and the dampers; `body_differences`, which follow the frames, the body's roll
    acceleration.

    The filters' intensities, start variances and outlier limits scale with the axle loads given
    at each step (the payload adaptation's, section 5.5), so that one set of settings fits a truck
    empty or laden; the springs' stiffness follows the spring loads at the `spring_frequency_*`.
    """

    def __init__(self, vehicle: VehicleParameters, noise: float, q_sum: float, q_gain: float, q_level: float,
                 q_rate: float, hold_max: float) -> None:
        """noise [N]: of one spring force, 1 sigma; q_sum [1/s5], q_gain [s3/m2], q_level [1/s], q_rate [1/s3]:
        the intensities per squared load of section 5.6."""
        self.intensities = (q_sum, q_gain, q_level, q_rate)
        self.ratios = (vehicle.roll_stiffness_ratio_f, vehicle.roll_stiffness_ratio_r)
        self.damper_time_constants = (vehicle.damper_time_constant_f, vehicle.damper_time_constant_r)  # s
        self.static_spring_loads = static_spring_loads(vehicle)  # N, where the damper time constants hold
        pair_noise = math.sqrt(2.0) * noise  # N, of the sum and of the difference of two readings
        # the load-dependent values are set by `_scale` before each step
        self.sums = [SpringSumFilter(pair_noise, hold_max) for _ in range(2)]
        self.differences = [SpringDifferenceFilter(pair_noise, hold_max, FORCE_ROLL_INPUT_ERROR,
                                                   FORCE_ROLL_LATERAL_ERROR) for _ in range(2)]
        self.body_differences = [SpringDifferenceFilter(pair_noise, hold_max) for _ in range(2)]
        self.vehicle = vehicle
        self.roll = BodyRollModel(vehicle.body_roll_frequency)
        self._roll_reference = self.roll_reference()  # the parameters' part of the roll frequency (5.5)

    def _parts(self) -> list:
        return self.sums + self.differences + self.body_differences + [self.roll]

    def reset(self) -> None:
        for f in self._parts():
            f.reset()

    def get_state(self) -> tuple:
        return tuple(f.get_state() for f in self._parts())

    def set_state(self, state: tuple) -> None:
        for f, s in zip(self._parts(), state):
            f.set_state(s)

    def damper_time_constants_at(self, spring_loads) -> tuple[float, float]:
        """The damper time constants tau (front, rear) [s] at the spring loads `spring_loads` (front,
        rear) [N], the payload adaptation's (section 5.6): the parameters' at the parameters' static
        spring loads, with the inverse square root of the load (the springs levelled to the load, the
        dampers keeping their damping ratio)."""
        out = []
        for tau, static, load in zip(self.damper_time_constants, self.static_spring_loads, spring_loads):
            out.append(tau * math.sqrt(static / load) if static > 0.0 else tau)
        return tuple(out)

    def spring_stiffnesses(self, spring_loads) -> tuple[float, float]:
        """Both springs' heave stiffness per axle (front, rear) [N/m], 2 k_s = 2 (2 pi f)^2 (S / 2) / g (section
        5.7): the `spring_frequency_*` f [Hz] at the spring loads S (front, rear) [N]."""
        v = self.vehicle
        out = []
        for frequency, load in zip((v.spring_frequency_f, v.spring_frequency_r), spring_loads):
            omega = 2.0 * math.pi * frequency
            out.append((omega * omega) * max(load, 0.0) / GRAVITY)
        return tuple(out)

    def body_lever_arms(self, spring_loads) -> tuple[float, float]:
        """The sprung CG's distances behind the front axle and ahead of the rear one [m] (section 5.7), d_f = L S_r /
        (S_f + S_r), d_r = L - d_f, from the spring loads S (front, rear) [N], both > 0."""
        wheelbase = self.vehicle.l_f + self.vehicle.l_r
        d_f = wheelbase * spring_loads[1] / (spring_loads[0] + spring_loads[1])
        return d_f, wheelbase - d_f

    def body_compliance(self, spring_loads, pitch_inertia: float) -> tuple[float, float, float]:
        """What a force on the springs of one axle does to the sprung body above each axle (section 5.7): the
        own-mode factors (c_ff m_f, c_rr m_r) [-] and the cross compliance c_fr [1/kg] of the body in heave and
        pitch, c_ii = 1 / m_s + d_i^2 / I_y, c_fr = 1 / m_s - d_f d_r / I_y, with the sprung mass m_s = (S_f +
        S_r) / g, its CG's distances d_f, d_r from the axles (`body_lever_arms`) and m_i = S_i / g the axles'
        shares, from the spring loads S (front, rear) [N]; `pitch_inertia` I_y [kg.m2]. Without it (or without
        loads), (1, 1, 0): each axle's springs carry a body of their own."""
        front, rear = spring_loads
        if not (pitch_inertia > 0.0 and front > 0.0 and rear > 0.0):
            return 1.0, 1.0, 0.0
        d_f, d_r = self.body_lever_arms(spring_loads)  # m
        inverse_mass = GRAVITY / (front + rear)        # 1/kg
        return ((inverse_mass + (d_f * d_f) / pitch_inertia) * (front / GRAVITY),
                (inverse_mass + (d_r * d_r) / pitch_inertia) * (rear / GRAVITY),
                inverse_mass - (d_f * d_r) / pitch_inertia)

    def roll_stiffnesses(self, heave_stiffness) -> tuple[float, float]:
        """The axles' roll stiffnesses (1 + q) 2 k_s l_s^2 [N.m/rad], front and rear, from the springs' heave stiffness
        2 k_s (front, rear) [N/m] (`spring_stiffnesses`), the anti-roll bars' share q included (section 5.7)."""
        v = self.vehicle
        return ((1.0 + self.ratios[0]) * ((heave_stiffness[0] * v.l_s_f) * v.l_s_f),
                (1.0 + self.ratios[1]) * ((heave_stiffness[1] * v.l_s_r) * v.l_s_r))

    def roll_margin(self, spring_loads, roll_lever: float, stiffness: float | None = None) -> tuple[float, float]:
        """The body's roll stiffness less its gravity moment, K - m_s g h_s [N.m/rad], and its sprung mass m_s [kg]
        (section 5.5): K [N.m/rad] the sum of `roll_stiffnesses` with the springs levelled to the spring loads S
        (front, rear) [N] (computed unless given as `stiffness`), m_s = (S_f + S_r) / g, h_s = `roll_lever` [m]."""
        if stiffness is None:
            front, rear = self.roll_stiffnesses(self.spring_stiffnesses(spring_loads))
            stiffness = front + rear
        sprung = (spring_loads[0] + spring_loads[1]) / GRAVITY
        return stiffness - (sprung * GRAVITY) * roll_lever, sprung

    def roll_reference(self) -> tuple[float, float, float] | None:
        """What `roll_frequency` takes from the parameters (section 5.5): at their static spring loads and
        `roll_lever`, the margin K - m_s g h_s [N.m/rad] (`roll_margin`), the roll inertia I = margin / (2 pi f0)^2
        [kg.m2] that their `body_roll_frequency` f0 implies, and the body's squared roll radius of gyration about
        its CG, k^2 = I_xx / m_s = (I - m_s h_s^2 + (m_s h_s)^2 / m) / m_s [m2]; None if f0 or the margin is not
        positive."""
        v = self.vehicle
        f0 = v.body_roll_frequency  # Hz
        if not f0 > 0.0:
            return None
        margin, sprung = self.roll_margin(self.static_spring_loads, v.roll_lever)
        if not margin > 0.0:
            return None
        omega = 2.0 * math.pi * f0
        inertia = margin / (omega * omega)
        moment = sprung * v.roll_lever  # kg.m
        own = (inertia - moment * v.roll_lever) + (moment * moment) / (sprung + (v.m_a_f + v.m_a_r))  # I_xx
        return margin, inertia, own / sprung

    def roll_frequency(self, spring_loads, roll_lever: float, stiffness: float | None = None) -> float:
        """The body's roll frequency [Hz] at the spring loads S (front, rear) [N] and the roll lever h_s [m] the
        payload adaptation weighs (section 5.5): f = sqrt((K - m_s g h_s) / I) / (2 pi), I = k^2 m_s + m_s h_s^2 -
        (m_s h_s)^2 / m (`roll_margin`; m = m_s + m_a_f + m_a_r), the roll radius of gyration k the parameters'
        `body_roll_frequency` f0 implies (`roll_reference`). The margin and I each at least INERTIA_FLOOR of their
        values at the parameters. f0 itself at the parameters' loads and lever, or without a reference. `stiffness`
        [N.m/rad]: K at these loads, if the caller has it (`roll_margin`)."""
        v = self.vehicle
        reference = self._roll_reference
        if reference is None or (tuple(spring_loads) == self.static_spring_loads and roll_lever == v.roll_lever):
            return v.body_roll_frequency
        margin0, inertia0, gyration_square = reference
        margin, sprung = self.roll_margin(spring_loads, roll_lever, stiffness)
        moment = sprung * roll_lever  # kg.m
        inertia = (gyration_square * sprung + moment * roll_lever) - (moment * moment) / (sprung + (v.m_a_f + v.m_a_r))
        margin = max(margin, INERTIA_FLOOR * margin0)
        inertia = max(inertia, INERTIA_FLOOR * inertia0)
        return v.body_roll_frequency * math.sqrt((margin * inertia0) / (margin0 * inertia))

    def _scale(self, axle: int, load: float) -> None:
        """The axle's filters for the axle load `load` [N] (W of section 5.6)."""
        q_sum, q_gain, q_level, q_rate = self.intensities
        roll_load = load / (1.0 + self.ratios[axle])  # N, W_roll: the springs' share of the roll moment's scale
        limit = OUTLIER_LOAD_SHARE * load             # N
        total = self.sums[axle]
        total.q, total.outlier_limit = q_sum * load * load, limit
        total.extras_start = (total.noise * total.noise, load * load, load * load)
        roll_square = roll_load * roll_load
        gain_deviation = ROLL_GAIN_SCALE * roll_load / GRAVITY  # N/(m/s2)
        for difference in (self.differences[axle], self.body_differences[axle]):
            difference.q_gain, difference.q_level, difference.q_rate = q_gain * roll_square, \
                q_level * roll_square, q_rate * roll_square
            difference.extras_start = (gain_deviation * gain_deviation, difference.noise * difference.noise,
                                       roll_square)
            difference.outlier_limit = limit

    def step(self, h: float, springs, a_y: float, axle_accelerations, loads, spring_loads,
             pitch_inertia: float = 0.0, roll_lever: float | None = None) -> tuple:
        """The spring forces (fl, fr, rl, rr) [N], a_y [m/s2] and the axles' accelerations (a_z_f, a_z_r [m/s2],
        a_phi_f, a_phi_r [rad/s2]) sampled h [s] after the previous sample; `loads` (front, rear) [N]: the axle
        loads the filters scale with; `spring_loads` (front, rear) [N]: the spring loads the springs' stiffness
        and the modes' damping follow; `pitch_inertia` [kg.m2]: the sprung body's (all three the payload
        adaptation's); `roll_lever` [m]: the payload adaptation's, for the body's roll frequency (`roll_frequency`;
        by default the parameter's). Returns the tracked spring forces (fl, fr, rl, rr) [N], the dampers' forces
        (sum front, sum rear, difference front, difference rear) [N], the body's roll acceleration [rad/s2] the roll
        modes and its roll with a_y give and its pitch acceleration [rad/s2, nose down positive] the heave modes
        give (section 5.7)."""
        v = self.vehicle
        taus = self.damper_time_constants_at(spring_loads)
        heave_stiffness = self.spring_stiffnesses(spring_loads)
        levers = (v.l_s_f, v.l_s_r)
        # the axles' shares of the roll stiffness (1 + q) 2 k_s l_s^2, and what each roll mode gives the body
        # (w^2 e + 2 zeta w de/dt, rad/s2) at the states before this sample
        weights = self.roll_stiffnesses(heave_stiffness)
        stiffness_sum = weights[0] + weights[1]
        frequency = self.roll_frequency(spring_loads, v.roll_lever if roll_lever is None else roll_lever,
                                        stiffness_sum)  # Hz (5.5)
        self.roll.omega = 2.0 * math.pi * frequency  # rad/s
        roll_damping = body_roll_damping_ratio(v, spring_loads, taus, frequency)
        roll, roll_rate = self.roll.step(h, a_y, roll_damping)
        roll_omega = self.roll.omega  # rad/s
        y_acceleration = self.roll.acceleration(a_y, roll_damping)  # m/s4
        shares = (weights[0] / stiffness_sum, weights[1] / stiffness_sum) if stiffness_sum > 0.0 else (0.0, 0.0)
        forces_modes = [body_roll_acceleration(d, roll_omega, roll_damping) for d in self.differences]
        body_modes = [body_roll_acceleration(d, roll_omega, roll_damping) for d in self.body_differences]
        # the body's heave and pitch: each axle's heave mode takes the other axle's spring and damper force (at the
        # states before this sample) through the cross compliance, its own through c_ii (section 5.7)
        own_f, own_r, cross = self.body_compliance(spring_loads, pitch_inertia)
        heave_own = (math.sqrt(own_f), math.sqrt(own_r))  # 1 exactly without the pitch
        heave_forces = self.heave_forces(heave_stiffness, taus)  # N, before this sample
        roll_ks = (heave_stiffness[0] * levers[0], heave_stiffness[1] * levers[1])  # N/rad, 2 k_s l_s
        out, sums, differences = [], [], []
        for axle, frequency in enumerate((v.spring_frequency_f, v.spring_frequency_r)):
            self._scale(axle, loads[axle])
            left, right = springs[2 * axle], springs[2 * axle + 1]
            heave_k = heave_stiffness[axle]  # N/m, 2 k_s
            roll_k = roll_ks[axle]  # N/rad, 2 k_s l_s
            total_filter = self.sums[axle]
            own = heave_own[axle]
            heave_omega = (2.0 * math.pi * frequency) * own       # rad/s
            heave_zeta = (math.pi * frequency * taus[axle]) * own  # -
            total = total_filter.step(h, left + right, axle_accelerations[axle] - cross * heave_forces[1 - axle],
                                      heave_k, heave_omega, heave_zeta, SpringSumFilter.REGRESSORS)
            # the roll mode: the body rolls with both axles, ROLL_COUPLING of the other's share an input (its
            # mode's acceleration before this sample), the rest of the body's stiffness and damping this mode's own;
            # the body's roll with a_y what the mode does not take (its G before this sample, this sample's y'';
            # section 5.7)
            coupling = ROLL_COUPLING * shares[1 - axle]
            roll_own = math.sqrt(1.0 - coupling)
            mode_omega, mode_zeta = roll_omega * roll_own, roll_damping * roll_own
            a_phi = axle_accelerations[2 + axle]  # rad/s2
            forces_filter = self.differences[axle]
            difference = forces_filter.step(h, left - right, a_phi - coupling * forces_modes[1 - axle], roll_k,
                                            mode_omega, mode_zeta, (roll, 1.0),
                                            lateral_roll_share(forces_filter, roll_k) * y_acceleration)
            self.body_differences[axle].step(h, left - right, a_phi - coupling * body_modes[1 - axle], roll_k,
                                             mode_omega, mode_zeta, (roll, 1.0))
            out += [0.5 * (total + difference), 0.5 * (total - difference)]
            # the dampers push with tau times the springs' rate (section 3.2): the heave mode's rate, and the
            # roll mode's with the rates of G y and r
            sums.append(taus[axle] * (heave_k * total_filter.x[1]))
            G, rate = forces_filter.x[2], forces_filter.x[4]
            differences.append(taus[axle] * ((roll_k * forces_filter.x[1] + G * roll_rate) + rate))
        # the body's roll acceleration: the axles' roll modes and the roll with the lateral acceleration (the
        # relative roll G y / kappa, the axle not rolling with it), weighted by their shares of the roll stiffness
        body = [body_roll_acceleration(d, roll_omega, roll_damping)
                - lateral_roll_share(d, roll_ks[axle]) * y_acceleration
                for axle, d in enumerate(self.body_differences)]
        roll_acceleration = shares[0] * body[0] + shares[1] * body[1]
        return tuple(out), tuple(sums + differences), roll_acceleration, self.pitch_acceleration(
            spring_loads, pitch_inertia, heave_stiffness, taus)

    def pitch_acceleration(self, spring_loads, pitch_inertia: float, heave_stiffness, taus) -> float:
        """The body's pitch acceleration [rad/s2, nose down positive] the heave modes' springs and dampers give
        (section 5.7): (d_r dF_r - d_f dF_f) / I_y, dF = K (e + tau de/dt) at the states after this sample; 0
        without the pitch inertia I_y [kg.m2] or the spring loads (front, rear) [N]. `heave_stiffness` K [N/m]
        and the dampers' `taus` [s], front and rear."""
        front, rear = spring_loads
        if not (pitch_inertia > 0.0 and front > 0.0 and rear > 0.0):
            return 0.0
        d_f, d_r = self.body_lever_arms(spring_loads)      # m
        forces = self.heave_forces(heave_stiffness, taus)  # N
        return (d_r * forces[1] - d_f * forces[0]) / pitch_inertia

    def heave_forces(self, heave_stiffness, taus) -> list[float]:
        """The heave modes' spring and damper forces K (e + tau de/dt) [N], front and rear, at the filters' states,
        from the springs' stiffness K [N/m] and the dampers' tau [s] (section 5.7)."""
        return [heave_stiffness[axle] * (self.sums[axle].x[0] + taus[axle] * self.sums[axle].x[1]) for axle in (0, 1)]
