"""Spring forces between their CAN frames, docs/method.md section 5.6. No FMI.

The bellow pressures come every 100 ms (ASC4) with about 1 kPa of noise; the estimator runs
at the communication step (10 ms). A held frame is 100 ms old at its end, and the vertical
forces take each axle's spring-force difference times (1 + q), q the anti-roll bar's share of
the roll stiffness (7.7 on the road truck's front axle), so both its age and its noise reach
the wheel loads amplified. Per axle, the sum and the difference of the two spring forces are
tracked separately:

- the sum S = F_s_l + F_s_r by a `KalmanDifferentiator` (section 4.5, constant jerk), whose
  prediction carries S forward between frames; intensity q_F_s_sum W^2, W the axle's load as the
  payload adaptation weighs it (section 5.5), noise sqrt(2) noise_F_s;
- the difference D = F_s_l - F_s_r by `RollRegressionFilter`: D = G y + r, the roll moment the
  springs carry follows the lateral acceleration (10 ms, little noise) through the body's roll
  mode (`BodyRollModel`: y is a_y through a lightly damped second-order lag at the vehicle's
  `body_roll_frequency`), with a gain G and a remainder r that the filter learns from the
  frames; between frames D = G y(t) + r(t).

Each filter measures only on a new frame (a value repeated within `hold_max` is a held frame),
and a frame further from its prediction than the axle's load (`OUTLIER_LOAD_SHARE` times) is an
outlier, only predicted over, unless the frame before was one too (two in a row are a real
change): one corrupted reading does not spoil the forces that follow.
The forces given back are (S + D) / 2 and (S - D) / 2.
"""

from __future__ import annotations

import math

from truck_contract.constants import GRAVITY
from truck_contract.vehicle import VehicleParameters

from .observers import KalmanDifferentiator, ThreeStateFilter, is_held_frame, is_outlier
from .payload import static_spring_loads

OUTLIER_LOAD_SHARE = 1.0  # -, a frame this many axle loads off its prediction is an outlier (5.6)
ROLL_GAIN_SCALE = 2.0     # -, start standard deviation of the roll gain G in W_roll / g (5.6)


def body_roll_damping_ratio(vehicle: VehicleParameters, spring_loads, damper_time_constants) -> float:
    """Damping ratio [-] of the sprung body's roll mode (section 5.6): zeta = pi f C / K with f the
    `body_roll_frequency` [Hz] and C / K [s] the roll damping over the roll stiffness,
    sum tau_d S l_s^2 / sum (1 + q) S l_s^2 over the axles: the spring loads S (front, rear) [N]
    stand for the spring rates (air springs levelled to their load), tau_d (front, rear) [s] are
    the damper time constants at those loads; 0 without dampers or loads."""
    weights = [max(load, 0.0) * l_s * l_s for load, l_s in zip(spring_loads, (vehicle.l_s_f, vehicle.l_s_r))]
    damping = damper_time_constants[0] * weights[0] + damper_time_constants[1] * weights[1]
    stiffness = ((1.0 + vehicle.roll_stiffness_ratio_f) * weights[0]
                 + (1.0 + vehicle.roll_stiffness_ratio_r) * weights[1])
    return math.pi * vehicle.body_roll_frequency * damping / stiffness if stiffness > 0.0 else 0.0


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


class RollRegressionFilter(ThreeStateFilter):
    """Kalman filter of one axle's spring-force difference D [N] on the body roll model's output y.

    Model (section 5.6): D = G y + r with y [m/s2] the `BodyRollModel`'s response to a_y (a_y itself
    without the roll mode) and the states x = (G [N/(m/s2)], r [N], dr/dt [N/s]);
    G a random walk of intensity q_gain [N2/(m/s2)2/s], r a random walk of intensity q_level
    [N2/s] plus the integral of dr/dt, itself a random walk of intensity q_rate [N2/s3].
    Predict over h with F = [[1, 0, 0], [0, 1, h], [0, 0, 1]] and
    Q = [[q_gain h, 0, 0], [0, q_level h + q_rate h^3/3, q_rate h^2/2], [0, q_rate h^2/2, q_rate h]];
    update on a new frame with the row H = (y, 1, 0) and the noise `noise` [N] unless it is an
    outlier, further than `outlier_limit` [N] from its prediction (`observers.is_outlier`). Start:
    x = (0, D, 0), P = diag(gain_variance, noise^2, rate_variance). P is held as its six upper
    entries (p00, p01, p02, p11, p12, p22); scalar arithmetic, in the order the C port repeats.
    """

    def __init__(self, q_gain: float, q_level: float, q_rate: float, noise: float, hold_max: float,
                 gain_variance: float, rate_variance: float, outlier_limit: float = math.inf) -> None:
        self.q_gain, self.q_level, self.q_rate = q_gain, q_level, q_rate
        self.noise, self.hold_max, self.outlier_limit = noise, hold_max, outlier_limit
        self.gain_variance, self.rate_variance = gain_variance, rate_variance
        self.reset()

    def step(self, h: float, z: float, a_y: float) -> float:
        """The difference z [N] and the regressor a_y [m/s2] (the roll model's y) sampled h [s] after
        the previous sample; returns D [N]."""
        r = self.noise * self.noise
        if not self.initialised:
            self.initialised = True
            self.x = (0.0, z, 0.0)
            self.P = (self.gain_variance, 0.0, 0.0, r, 0.0, self.rate_variance)
            self.last_measurement, self.held_time = z, 0.0
            return z
        G, level, rate = self.x
        p00, p01, p02, p11, p12, p22 = self.P
        if h > 0.0:
            # predict: G unchanged, r += h dr/dt; P = F P F^T + Q
            level = level + h * rate
            h2 = h * h
            p00 = p00 + self.q_gain * h
            p01 = p01 + h * p02
            p11 = p11 + h * (2.0 * p12 + h * p22) + (self.q_level * h + self.q_rate * (h2 * h / 3.0))
            p12 = p12 + h * p22 + self.q_rate * (h2 / 2.0)
            p22 = p22 + self.q_rate * h
            self.held_time += h
            if not is_held_frame(z, self.last_measurement, self.held_time, self.hold_max):
                # update with z = G a_y + r: n = P H^T, s = H P H^T + noise^2, K = n / s
                n0 = a_y * p00 + p01
                n1 = a_y * p01 + p11
                n2 = a_y * p02 + p12
                s = a_y * n0 + n1 + r
                innovation = z - (G * a_y + level)
                outlier = is_outlier(innovation, self.outlier_limit, self.after_outlier)
                if not outlier:
                    G, level, rate = G + n0 / s * innovation, level + n1 / s * innovation, rate + n2 / s * innovation
                    p00, p01, p02 = p00 - n0 * n0 / s, p01 - n0 * n1 / s, p02 - n0 * n2 / s
                    p11, p12, p22 = p11 - n1 * n1 / s, p12 - n1 * n2 / s, p22 - n2 * n2 / s
                self.last_measurement, self.held_time, self.after_outlier = z, 0.0, outlier
        self.x = (G, level, rate)
        self.P = (p00, p01, p02, p11, p12, p22)
        return G * a_y + level


class SpringForceTracker:
    """The four spring forces [N] between their frames (section 5.6), per axle sum and difference.

    The filters' intensities, start variances and outlier limits scale with the axle loads given
    at each step (the payload adaptation's, section 5.5), so that one set of settings fits a truck
    empty or laden.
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
        self.sums = [KalmanDifferentiator(1.0, pair_noise, hold_max) for _ in range(2)]
        self.differences = [RollRegressionFilter(0.0, 0.0, 0.0, pair_noise, hold_max, 0.0, 0.0) for _ in range(2)]
        self.vehicle = vehicle
        self.roll = BodyRollModel(vehicle.body_roll_frequency)

    def _parts(self) -> list:
        return self.sums + self.differences + [self.roll]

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

    def damper_differences(self, spring_loads) -> tuple[float, float]:
        """The dampers' left minus right force per axle (front, rear) [N], section 5.6: the damper
        time constant at `spring_loads` (front, rear) [N] (`damper_time_constants_at`) times the rate
        of the difference, G dy/dt + dr/dt [N/s]."""
        return tuple(tau * (difference.x[2] + difference.x[0] * self.roll.rate)
                     for tau, difference in zip(self.damper_time_constants_at(spring_loads), self.differences))

    def _scale(self, axle: int, load: float) -> None:
        """The axle's filters for the axle load `load` [N] (W of section 5.6)."""
        q_sum, q_gain, q_level, q_rate = self.intensities
        roll_load = load / (1.0 + self.ratios[axle])  # N, W_roll: the springs' share of the roll moment's scale
        limit = OUTLIER_LOAD_SHARE * load             # N
        total, difference = self.sums[axle], self.differences[axle]
        total.q, total.outlier_limit, total.initial_variances = q_sum * load * load, limit, (load * load, load * load)
        roll_square = roll_load * roll_load
        difference.q_gain, difference.q_level, difference.q_rate = q_gain * roll_square, q_level * roll_square, \
            q_rate * roll_square
        gain_deviation = ROLL_GAIN_SCALE * roll_load / GRAVITY  # N/(m/s2)
        difference.gain_variance = gain_deviation * gain_deviation
        difference.rate_variance, difference.outlier_limit = roll_square, limit

    def step(self, h: float, springs, a_y: float, loads, spring_loads) -> tuple[float, float, float, float]:
        """The spring forces (fl, fr, rl, rr) [N] and a_y [m/s2] sampled h [s] after the previous sample;
        `loads` (front, rear) [N]: the axle loads the filters scale with; `spring_loads` (front, rear)
        [N]: the spring loads the body's roll damping follows (both the payload adaptation's)."""
        out = []
        damping_ratio = body_roll_damping_ratio(self.vehicle, spring_loads, self.damper_time_constants_at(spring_loads))
        roll, _ = self.roll.step(h, a_y, damping_ratio)
        for axle in (0, 1):
            self._scale(axle, loads[axle])
            left, right = springs[2 * axle], springs[2 * axle + 1]
            self.sums[axle].step(h, left + right)
            total = self.sums[axle].x[0]
            difference = self.differences[axle].step(h, left - right, roll)
            out += [0.5 * (total + difference), 0.5 * (total - difference)]
        return tuple(out)
