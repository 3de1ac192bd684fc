"""The wheels' angular acceleration from the wheel speeds, the measured torques and a tyre model
(docs/method.md section 4.7).

`WheelTyreFilter` is a Kalman filter for one axle's wheels with the states

    omega [rad/s], F [N], dF/dt [N/s], b [N],      F = (T - I_w domega/dt) / r_w,

F being the force the wheels' spin equation reacts at the contact (the longitudinal force plus
the rolling resistance, section 5.1). The spin equation and a first-order relaxation of the
tyres' slip give, with the slip stiffness C = c F_z and the relaxation length sigma:

    I_w domega/dt = T - r_w F,
    d2F/dt2 = w_n^2 (T / r_w - I_w a_x / r_w^2 + b - F) - (v / sigma) dF/dt + noise,
    w_n^2 = C r_w^2 / (sigma I_w),

where T [N.m] is the axle's measured torque, a_x [m/s2] the measured longitudinal acceleration
(the wheels' ground speed changes by about a_x), F_z [N] the axle's dynamic load, v [m/s] the speed and b
an offset, a random walk, for what a_x misses of the ground acceleration (a grade, an
accelerometer offset, the body-frame a_x's -r v_y in a curve). At a steady a_x the model's F is
the quasi-static T / r_w - I_w a_x / r_w^2 + b; after a torque step it follows the step as the
wheel and its tyre do, which a differentiator of the wheel speed alone cannot (it lags by its
own bandwidth while T steps at once). The noise on d2F/dt2 (`q` per squared axle load) lets F
leave the model where the tyre leaves its linear range, and the torque's noise (`noise_T`)
enters through the model. Each new CAN frame of the wheel speed is a measurement of omega; held
frames are not (section 4.5's rule).

The tyre's force follows its load (section 4.8): F = C kappa with C = c F_z, so at a given slip F
moves with F_z, dF/dt = (dF_z/dt / F_z) F + C dkappa/dt. Each step first scales F and dF/dt (and
their rows of P) by the ratio of the step's load to the last step's, then predicts at the new load.

Discretisation: the trapezoidal rule (Tustin) over the step, the torque and a_x held at the
sample's values; it is stable for any step and places the tyre mode's frequency 0.5-8 % low at
the 10 ms steps of the FMU on the bundled trucks.

P is held as a flat list of the full 4 x 4 matrix, kept symmetric. Scalar arithmetic, in the
order the C port repeats (estimator_core.c wheel_filter_step).
"""

from __future__ import annotations

from truck_contract.algebra import select

from .observers import FullCovarianceFilter, is_held_frame

STATE_COUNT = 4           # omega [rad/s], F [N], dF/dt [N/s], the offset b [N]
MIN_SPEED = 1.0           # m/s, the tyre model's damping v / sigma is taken at least at this speed
INITIAL_FORCE_SHARE = 0.1     # -, 1 sigma of F at the first sample, per axle load
INITIAL_FORCE_RATE = 10.0     # 1/s, 1 sigma of dF/dt at the first sample, per axle load
INITIAL_OFFSET_SHARE = 0.01   # -, 1 sigma of the offset b at the first sample, per axle load
MIN_LOAD_SHARE = 0.1          # -, the filters' dynamic axle load is taken at least at this share of the static one


def wheel_filter_load(dynamic_load: float, static_load: float) -> float:
    """The axle load [N] a wheel filter takes (section 4.8): the dynamic one, at least MIN_LOAD_SHARE of the
    static one, so that a wheel that lifts does not scale its force to nothing and back."""
    floor = MIN_LOAD_SHARE * static_load
    return select(dynamic_load > floor, dynamic_load, floor)


def wheel_constants(wheel_inertia: float, wheel_radius: float, slip_stiffness: float,
                    relaxation_length: float) -> tuple[float, ...]:
    """The filter's constants of one axle: 1 / I_w [1/(kg.m2)], 1 / r_w [1/m], I_w / r_w^2 [kg],
    w_n^2 per axle load c r_w^2 / (sigma I_w) [1/(N.s2)], 1 / sigma [1/m], r_w / (2 I_w) [1/(kg.m)]."""
    return (1.0 / wheel_inertia, 1.0 / wheel_radius, wheel_inertia / (wheel_radius * wheel_radius),
            (slip_stiffness * wheel_radius * wheel_radius) / (relaxation_length * wheel_inertia),
            1.0 / relaxation_length, (0.5 * wheel_radius) / wheel_inertia)


class WheelTyreFilter(FullCovarianceFilter):
    """Observer 4's filter of one axle's wheel speed, section 4.7."""

    STATE_COUNT = STATE_COUNT

    def __init__(self, wheel_inertia: float, wheel_radius: float, slip_stiffness: float, relaxation_length: float,
                 q: float, q_offset: float, noise_torque: float, noise_speed: float, hold_max: float) -> None:
        """wheel_inertia [kg.m2] and wheel_radius [m] of the axle; slip_stiffness [-] C / F_z;
        relaxation_length [m]; q [1/s3] the white d2F/dt2 and q_offset [1/s] the random walk of the
        offset, per squared axle load; noise_torque
        [N.m] and noise_speed [rad/s] 1 sigma; hold_max [s] as section 4.5."""
        if not (wheel_inertia > 0.0 and wheel_radius > 0.0 and slip_stiffness > 0.0 and relaxation_length > 0.0
                and q > 0.0 and q_offset > 0.0 and noise_torque > 0.0 and noise_speed > 0.0 and hold_max >= 0.0):
            raise ValueError("wheel and tyre filter: every setting must be > 0 (hold_max >= 0)")
        self.I_w, self.r_w = float(wheel_inertia), float(wheel_radius)
        self.slip_stiffness, self.relaxation_length = float(slip_stiffness), float(relaxation_length)
        self.q, self.q_offset = float(q), float(q_offset)
        self.noise_torque, self.noise_speed = float(noise_torque), float(noise_speed)
        self.hold_max = float(hold_max)
        self.constants = wheel_constants(self.I_w, self.r_w, self.slip_stiffness, self.relaxation_length)
        self.reset()

    def reset(self) -> None:
        super().reset()
        self.last_load = 0.0  # N, the axle load of the last step

    def get_state(self) -> tuple:
        return super().get_state(), self.last_load

    def set_state(self, state: tuple) -> None:
        filter_state, self.last_load = state
        super().set_state(filter_state)

    def angular_acceleration(self, torque: float) -> float:
        """domega/dt [rad/s2] = (T - r_w F) / I_w at the measured torque T [N.m]."""
        return (torque - self.r_w * self.x[1]) * self.constants[0]

    def step(self, h: float, omega: float, torque: float, a_x: float, load: float, speed: float) -> float:
        """Take the sample measured h [s] after the previous one: omega [rad/s], the axle's torque
        [N.m], a_x [m/s2], the axle's dynamic load [N] (`wheel_filter_load`) and the speed [m/s]. Return
        the estimate of domega/dt [rad/s2]."""
        x, P = self.x, self.P
        if not self.initialised:
            self.initialised = True
            x[0] = omega
            x[1] = self._quasi_static_force(torque, a_x)
            x[2] = x[3] = 0.0
            P[0] = self.noise_speed * self.noise_speed
            P[5] = (INITIAL_FORCE_SHARE * load) * (INITIAL_FORCE_SHARE * load)
            P[10] = (INITIAL_FORCE_RATE * load) * (INITIAL_FORCE_RATE * load)
            P[15] = (INITIAL_OFFSET_SHARE * load) * (INITIAL_OFFSET_SHARE * load)
            self.last_measurement, self.held_time = omega, 0.0
            self.last_load = load
            return self.angular_acceleration(torque)
        if not h > 0.0:
            return self.angular_acceleration(torque)
        self._follow_load(load)
        self._predict(h, torque, a_x, load, speed)
        self.held_time += h
        if is_held_frame(omega, self.last_measurement, self.held_time, self.hold_max):
            return self.angular_acceleration(torque)  # a held frame (section 4.5)
        self.last_measurement, self.held_time = omega, 0.0
        self._update(omega)
        return self.angular_acceleration(torque)

    def _quasi_static_force(self, torque: float, a_x: float) -> float:
        """T / r_w - I_w a_x / r_w^2 [N]: F when the wheels' ground speed changes at a_x."""
        _, inverse_radius, inertia_over_radius_squared = self.constants[:3]
        return torque * inverse_radius - inertia_over_radius_squared * a_x

    def _follow_load(self, load: float) -> None:
        """F and dF/dt, and their rows and columns of P, times load / last_load: the slip stiffness c F_z
        follows the axle load [N] (section 4.8)."""
        ratio = load / self.last_load if (self.last_load > 0.0 and load > 0.0) else 1.0
        self.last_load = load
        if ratio == 1.0:
            return
        x, P = self.x, self.P
        x[1] *= ratio
        x[2] *= ratio
        square = ratio * ratio
        # P times diag(1, r, r, 1) on both sides, row by row
        P[:] = (P[0], P[1] * ratio, P[2] * ratio, P[3],
                P[4] * ratio, P[5] * square, P[6] * square, P[7] * ratio,
                P[8] * ratio, P[9] * square, P[10] * square, P[11] * ratio,
                P[12], P[13] * ratio, P[14] * ratio, P[15])

    def _predict(self, h: float, torque: float, a_x: float, load: float, speed: float) -> None:
        """x = Phi x + (input), P = Phi P Phi^T + Q, the trapezoidal rule over h [s]."""
        x, P = self.x, self.P
        inverse_inertia, inverse_radius, _, stiffness_per_load, inverse_sigma, half_radius_over_inertia = \
            self.constants
        w = stiffness_per_load * (load if load > 0.0 else 0.0)  # w_n^2 [1/s2]; no load, no tyre stiffness
        half_hd = (0.5 * h) * (max(abs(speed), MIN_SPEED) * inverse_sigma)  # h d / 2, d = 2 zeta w_n [1/s]
        hw = h * w
        hh_w = (0.25 * h) * hw
        inverse_det = 1.0 / ((1.0 + half_hd) + hh_w)
        a = ((1.0 + half_hd) - hh_w) * inverse_det  # Phi_FF
        b = ((1.0 - half_hd) - hh_w) * inverse_det  # Phi_GG
        c = h * inverse_det                         # Phi_FG
        e = -hw * inverse_det                       # Phi_GF
        a_b = 1.0 - a                               # Phi_Fb, and -e is Phi_Gb
        k = half_radius_over_inertia * h            # omega's trapezoid on F
        # Phi, row by row: (1, f1, f2, f3), (0, a, c, a_b), (0, e, b, -e), (0, 0, 0, 1)
        f1, f2, f3 = -k * (1.0 + a), -k * c, -k * a_b
        deviation = x[1] - (self._quasi_static_force(torque, a_x) + x[3])
        force = (x[1] - deviation) + (a * deviation + c * x[2])
        x[0] = (x[0] + (h * torque) * inverse_inertia) - k * (x[1] + force)
        x[2] = e * deviation + b * x[2]
        x[1] = force
        # M = Phi P (the entries Phi P Phi^T needs), then the upper triangle of M Phi^T
        p00, p01, p02, p03, p11, p12, p13, p22, p23, p33 = (P[0], P[1], P[2], P[3], P[5], P[6], P[7], P[10],
                                                            P[11], P[15])
        m00 = ((p00 + f1 * p01) + f2 * p02) + f3 * p03
        m01 = ((p01 + f1 * p11) + f2 * p12) + f3 * p13
        m02 = ((p02 + f1 * p12) + f2 * p22) + f3 * p23
        m03 = ((p03 + f1 * p13) + f2 * p23) + f3 * p33
        m11 = (a * p11 + c * p12) + a_b * p13
        m12 = (a * p12 + c * p22) + a_b * p23
        m13 = (a * p13 + c * p23) + a_b * p33
        m21 = (e * p11 + b * p12) - e * p13
        m22 = (e * p12 + b * p22) - e * p23
        m23 = (e * p13 + b * p23) - e * p33
        # the step's sensitivity to the torque [per N.m]: its noise enters as process noise
        g1 = a_b * inverse_radius
        g0, g2 = h * inverse_inertia - k * g1, -e * inverse_radius
        torque_variance = self.noise_torque * self.noise_torque
        q = (self.q * load) * load                 # white d2F/dt2 [N2/s3]
        q_offset = (self.q_offset * load) * load   # random walk of the offset [N2/s]
        p00 = (((m00 + f1 * m01) + f2 * m02) + f3 * m03) + torque_variance * (g0 * g0)
        p01 = ((a * m01 + c * m02) + a_b * m03) + torque_variance * (g0 * g1)
        p02 = ((e * m01 + b * m02) - e * m03) + torque_variance * (g0 * g2)
        p11 = (((a * m11 + c * m12) + a_b * m13) + torque_variance * (g1 * g1)) + q * ((h * h) * h / 3.0)
        p12 = (((e * m11 + b * m12) - e * m13) + torque_variance * (g1 * g2)) + q * (h * h / 2.0)
        p22 = (((e * m21 + b * m22) - e * m23) + torque_variance * (g2 * g2)) + q * h
        p33 = p33 + q_offset * h
        P[:] = (p00, p01, p02, m03, p01, p11, p12, m13, p02, p12, p22, m23, m03, m13, m23, p33)

    def _update(self, omega: float) -> None:
        """The measurement omega [rad/s] = x[0] + noise."""
        n, x, P = STATE_COUNT, self.x, self.P
        s = P[0] + self.noise_speed * self.noise_speed
        innovation = omega - x[0]
        self._correct((P[0], P[n], P[2 * n], P[3 * n]), s, innovation)
