"""Reference truck plant: a two-axle truck richer than the estimator's model (docs/method.md section 9).

Degrees of freedom (body frame at the CG, ISO 8855, small pitch and roll angles):

- planar motion: v_x, v_y, yaw rate r, heading psi, position X, Y, travelled distance s;
- four wheels' spin omega (fl, fr, rl, rr), driven by half the axle's drive torque (open
  differential) and braked by half the axle's brake torque; rolling-resistance moment
  f_rr F_z r_w;
- tyres: Magic Formula, combined slip, load dependent (`tyre.py`), with first-order transient
  slip (relaxation lengths sigma_x, sigma_y): sigma_x dk/dt = (omega r_w - v_long) - |v_long| k,
  sigma_y da/dt = v_lat - |v_long| a, the slips of the contact point (which the axle's roll about
  its joint moves sideways at h_rc dphi_a/dt); twin tyres, twin_spacing_r apart on one hub, share
  the wheel position's load and spin, each with its own longitudinal slip (they scrub as the truck
  yaws);
- sprung body: heave z_s, roll phi about the roll axis (through the roll centres h_rc), pitch
  theta, coupled to the planar motion by the sprung mass m_s at h_s above the roll axis;
- each axle: heave z_a of the unsprung mass on the tyres' vertical stiffness and damping, and
  roll phi_a about its joint to the body at the roll centre h_rc, d = h_rc - h_a above the
  axle's CG, so that a roll of the axle moves its CG sideways by d phi_a; the springs and
  dampers to the body at +-l_s, the anti-roll bar's k_arb (phi - phi_a) between axle and body:
      m a_p - m_s h_s phi'' + sum m_a d phi_a''  = sum F_y          (a_p = dv_y/dt + r v_x)
      I_xs phi'' - m_s h_s a_p                   = m_s g h_s phi + M_roll
      (I_a + m_a d^2) phi_a'' + m_a d a_p        = l_t (F_z_l - F_z_r) - l_s (dF_susp_l - dF_susp_r)
                                                   + h_rc F_y + k_arb (phi - phi_a)
      m a_px + m_s h_p theta''                   = sum F_x - F_drag   (a_px = dv_x/dt - r v_y)
      I_ys theta'' + m_s h_p a_px                = m_s g h_p theta + M_pitch
      m_a z_a''                                  = sum dF_z - sum dF_susp
  with M_roll, M_pitch from the springs, dampers and anti-roll bars at the four corners, so that
  the load transfer comes out of the dynamics;
- road: flat or ISO 8608 (`road.py`); aerodynamic drag 0.5 rho CdA v_x |v_x|.

Displacements are measured from the static equilibrium on flat ground; static preloads come
from the axle loads. What the estimator's model lacks, and this plant has: tyre slip and
relaxation, left/right force differences (a yaw moment), rolling resistance (a wheel moment
the wheel equation books as force), drag, roll/pitch inertial coupling of the accelerations
at the sprung CG, damper forces (not in the air-spring pressure), the axle's own lateral
inertia, road input, and sensor sampling (`sensors.py`).

Integration: classical Runge-Kutta 4 with internal sub-steps of at most `max_substep`
(2.5 ms), inputs held over the communication step. The stiffest modes (wheel spin with
transient slip, about 100 rad/s; axle hop and roll, 50-80 rad/s) keep |lambda| h <= 0.3, well
inside RK4's stability limit of 2.78 (checked in tests/test_plant.py from the Jacobian).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, NamedTuple

import numpy as np

from truck_contract.constants import GRAVITY

from .parameters import TruckDescription
from .road import RoadProfile


class MotionState(NamedTuple):
    """The truck's integrator state (order of the RK4 vector `TruckPlantModel.state`)."""

    X: Annotated[float, "m"] = 0.0           # position of the CG in the ground frame
    Y: Annotated[float, "m"] = 0.0
    psi: Annotated[float, "rad"] = 0.0       # heading
    s: Annotated[float, "m"] = 0.0           # travelled distance
    v_x: Annotated[float, "m/s"] = 0.0       # velocity of the CG in the body frame
    v_y: Annotated[float, "m/s"] = 0.0
    r: Annotated[float, "rad/s"] = 0.0       # yaw rate
    omega_fl: Annotated[float, "rad/s"] = 0.0  # wheel spin speeds
    omega_fr: Annotated[float, "rad/s"] = 0.0
    omega_rl: Annotated[float, "rad/s"] = 0.0
    omega_rr: Annotated[float, "rad/s"] = 0.0
    kappa_fl: Annotated[float, "-"] = 0.0    # transient longitudinal slips
    kappa_fr: Annotated[float, "-"] = 0.0
    kappa_rl: Annotated[float, "-"] = 0.0
    kappa_rr: Annotated[float, "-"] = 0.0
    kappa_rl_inner: Annotated[float, "-"] = 0.0  # the inner twin tyres' (0 without twins)
    kappa_rr_inner: Annotated[float, "-"] = 0.0
    alpha_fl: Annotated[float, "-"] = 0.0    # transient lateral slips (tan of the slip angle)
    alpha_fr: Annotated[float, "-"] = 0.0
    alpha_rl: Annotated[float, "-"] = 0.0
    alpha_rr: Annotated[float, "-"] = 0.0
    z_s: Annotated[float, "m"] = 0.0         # sprung body: heave and its rate
    w_s: Annotated[float, "m/s"] = 0.0
    phi: Annotated[float, "rad"] = 0.0       # roll and its rate
    p: Annotated[float, "rad/s"] = 0.0
    theta: Annotated[float, "rad"] = 0.0     # pitch and its rate
    q: Annotated[float, "rad/s"] = 0.0
    z_af: Annotated[float, "m"] = 0.0        # front axle: heave, its rate, roll, its rate
    w_af: Annotated[float, "m/s"] = 0.0
    phi_af: Annotated[float, "rad"] = 0.0
    p_af: Annotated[float, "rad/s"] = 0.0
    z_ar: Annotated[float, "m"] = 0.0        # rear axle, the same four
    w_ar: Annotated[float, "m/s"] = 0.0
    phi_ar: Annotated[float, "rad"] = 0.0
    p_ar: Annotated[float, "rad/s"] = 0.0


STATE_NAMES = MotionState._fields
_I = {name: i for i, name in enumerate(STATE_NAMES)}


def _slice(first: str, last: str) -> slice:
    return slice(_I[first], _I[last] + 1)


# Named slices of the state vector (order and units of MotionState).
PLANAR = _slice("X", "r")               # X, Y, psi, s, v_x, v_y, r
OMEGA = _slice("omega_fl", "omega_rr")  # wheel spin speeds fl, fr, rl, rr
KAPPA = _slice("kappa_fl", "kappa_rr_inner")  # transient longitudinal slips of the tyres (TYRE_POSITION)
ALPHA = _slice("alpha_fl", "alpha_rr")  # transient lateral slips
BODY = _slice("z_s", "q")               # sprung body z_s, w_s, phi, p, theta, q
FRONT_AXLE = _slice("z_af", "p_af")     # front axle z_a, w_a, phi_a, p_a
REAR_AXLE = _slice("z_ar", "p_ar")      # rear axle, the same four
BRAKE_SPEED = 0.5  # rad/s, wheel speed over which a brake torque reaches its full value (tanh)
TYRE_POSITION = np.array([0, 1, 2, 3, 2, 3])  # the wheel position (fl, fr, rl, rr) of each tyre of KAPPA
MAX_SUBSTEPS = 100_000  # RK4 sub-steps in one call of step(): beyond, the step is refused (a host's mistake)


@dataclass
class Commands:
    """Driver commands held over a communication step."""

    delta: float = 0.0      # rad, road-wheel steering angle of the front axle
    T_drive_f: float = 0.0  # N.m, drive torque on the front axle (0 for a 4x2)
    T_drive_r: float = 0.0  # N.m, drive torque on the rear axle
    T_brake_f: float = 0.0  # N.m, brake torque capacity on the front axle (>= 0)
    T_brake_r: float = 0.0  # N.m, rear


class TruckPlantModel:
    """The plant's equations and integrator, no FMI."""

    def __init__(self, truck: TruckDescription, road: RoadProfile | None = None,
                 max_substep: float = 2.5e-3) -> None:
        self.truck = truck
        self.road = road if road is not None else RoadProfile()
        self.max_substep = max_substep
        v, p = truck.vehicle, truck.plant
        m_s = truck.sprung_mass
        self.m_s = m_s
        # corner geometry, order fl, fr, rl, rr
        self.x = np.array([v.l_f, v.l_f, -v.l_r, -v.l_r])              # m, axle positions
        self.y_t = np.array([v.l_t_f, -v.l_t_f, v.l_t_r, -v.l_t_r])    # m, tyre contact
        self.y_s = np.array([v.l_s_f, -v.l_s_f, v.l_s_r, -v.l_s_r])    # m, spring line
        self.h_rc = np.array([v.h_rc_f] * 2 + [v.h_rc_r] * 2)          # m, the axles' roll joints
        self.n_tyres = np.array([p.tyres_front] * 2 + [p.tyres_rear] * 2, dtype=float)
        # the tyres: one per position, and the rear twins' inner ones (TYRE_POSITION), each at its lateral offset
        # from its position's centre (twin tyres a twin spacing apart); the inner twins weigh 0 without twins
        twin = 0.5 * v.twin_spacing_r if p.tyres_rear == 2 else 0.0  # m
        self.tyre_offset = np.array([0.0, 0.0, twin, -twin, -twin, twin])
        inner = 0.5 if p.tyres_rear == 2 else 0.0
        self.tyre_share = np.array([1.0, 1.0, 1.0 - inner, 1.0 - inner, inner, inner])  # -, of the position's load
        self.tyre_y = self.y_t[TYRE_POSITION] + self.tyre_offset  # m, each tyre's contact, laterally
        self.I_w = np.array([v.I_w_f / 2] * 2 + [v.I_w_r / 2] * 2)      # kg.m2 per wheel
        self.r_w = np.array([v.r_w_f] * 2 + [v.r_w_r] * 2)              # m
        self.k_s = np.array([p.k_s_f] * 2 + [p.k_s_r] * 2)
        self.c_s = np.array([truck.damping[0]] * 2 + [truck.damping[1]] * 2)
        self.k_arb = np.array(truck.anti_roll_stiffness)  # N.m/rad, front, rear
        self.k_t = self.n_tyres * truck.tyre.vertical_stiffness
        self.c_t = self.n_tyres * truck.tyre.vertical_damping
        # static loads (flat ground): tyres F_z0, springs F_s0 per corner
        self.F_z0 = np.repeat(v.static_wheel_loads(), 2)  # N
        self.F_s0 = self.F_z0 - np.repeat([v.m_a_f * GRAVITY / 2.0, v.m_a_r * GRAVITY / 2.0], 2)
        # sprung-mass CG height and its lever arms above the roll / pitch axis
        self.h_s = truck.roll_lever
        self.I_xs = truck.roll_inertia
        self.I_ys = v.I_y_s + m_s * self.h_s ** 2
        # the lateral, body roll and axle roll accelerations' mass matrix (a_p, phi'', phi_af'', phi_ar''):
        # the axles' CGs d = h_rc - h_a below their joints
        m_a = np.array([v.m_a_f, v.m_a_r])
        depth = np.array([v.h_rc_f - v.h_a_f, v.h_rc_r - v.h_a_r])  # m
        roll = np.diag([v.m, self.I_xs, *(np.array([v.I_a_f, v.I_a_r]) + m_a * depth ** 2)])
        roll[0, 1] = roll[1, 0] = -m_s * self.h_s
        roll[0, 2:] = roll[2:, 0] = m_a * depth
        pitch = np.array([[v.m, m_s * self.h_s], [m_s * self.h_s, self.I_ys]])
        self._roll_inverse, self._pitch_inverse = np.linalg.inv(roll), np.linalg.inv(pitch)
        self.state = np.zeros(len(STATE_NAMES))
        self.time = 0.0

    # -- set-up ------------------------------------------------------------------------------

    def reset(self, speed: float, time: float = 0.0) -> None:
        """Static equilibrium, driving straight at `speed` [m/s], wheels rolling freely."""
        self.state = np.zeros(len(STATE_NAMES))
        self.state[_I["v_x"]] = speed
        self.state[OMEGA] = speed / self.r_w
        self.time = time

    # -- equations ---------------------------------------------------------------------------

    def derivative(self, y: np.ndarray, c: Commands, outputs: bool = False):
        """dy/dt for state y under commands c; with `outputs`, also the measured quantities."""
        v_x, v_y, r = y[_I["v_x"]], y[_I["v_y"]], y[_I["r"]]
        z_s, w_s, phi, p_rate, theta, q = y[BODY]
        front, rear = y[FRONT_AXLE], y[REAR_AXLE]
        # each axle's heave, heave rate, roll and roll rate, per corner (fl, fr, rl, rr)
        z_a, w_a, phi_a, p_a = (np.array([front[i], front[i], rear[i], rear[i]]) for i in range(4))

        sin_w, cos_w, v_long, v_lat = self._wheel_velocities(c.delta, v_x, v_y, r, p_a)
        v_tyre = self._tyre_speeds(sin_w, cos_w, v_x, v_y, r)
        F_z, dF_spring, dF_susp, arb = self._vertical_forces(y[_I["s"]], v_x, z_a, w_a, phi_a, p_a,
                                                             z_s, w_s, phi, p_rate, theta, q,
                                                             np.array([front[2], rear[2]]))
        F_x_w, F_y_w, F_xb, F_yb, yaw_moment = self._tyre_forces(F_z, y[KAPPA], y[ALPHA], sin_w, cos_w)
        T_wheel, omega_dot, kappa_dot, alpha_dot = self._wheel_spin(c, y[OMEGA], y[KAPPA], y[ALPHA], F_z, F_x_w,
                                                                    v_tyre, v_long, v_lat)
        z_a_dd, axle_moments = self._axle_heave_and_roll_moments(F_z, dF_susp, F_yb, arb)
        a_p, phi_dd, phi_a_dd, a_px, theta_dd, r_dot, z_s_dd = self._body_accelerations(
            v_x, phi, theta, dF_susp, arb, F_xb, F_yb, yaw_moment, axle_moments)

        psi = y[_I["psi"]]
        dy = np.empty_like(y)
        dy[PLANAR] = (v_x * math.cos(psi) - v_y * math.sin(psi), v_x * math.sin(psi) + v_y * math.cos(psi), r, v_x,
                      a_px + r * v_y, a_p - r * v_x, r_dot)
        dy[OMEGA], dy[KAPPA], dy[ALPHA] = omega_dot, kappa_dot, alpha_dot
        dy[BODY] = (w_s, z_s_dd, p_rate, phi_dd, q, theta_dd)
        dy[FRONT_AXLE] = (w_a[0], z_a_dd[0], p_a[0], phi_a_dd[0])
        dy[REAR_AXLE] = (w_a[2], z_a_dd[1], p_a[2], phi_a_dd[1])
        if not outputs:
            return dy
        omega, h = y[OMEGA], self.h_s
        exact = {
            "delta": c.delta, "T_f": T_wheel[0] + T_wheel[1], "T_r": T_wheel[2] + T_wheel[3],
            "yaw_rate": r, "omega_f": 0.5 * (omega[0] + omega[1]), "omega_r": 0.5 * (omega[2] + omega[3]),
            # accelerometer at the sprung-mass CG, kinematic (gravity removed), body frame
            "a_x": a_px + h * theta_dd, "a_y": a_p - h * phi_dd,
            "F_s_fl": self.F_s0[0] + dF_spring[0], "F_s_fr": self.F_s0[1] + dF_spring[1],
            "F_s_rl": self.F_s0[2] + dF_spring[2], "F_s_rr": self.F_s0[3] + dF_spring[3],
            "a_z_f": z_a_dd[0], "a_z_r": z_a_dd[1], "a_phi_f": phi_a_dd[0], "a_phi_r": phi_a_dd[1],
        }
        truth = {
            "F_x_f_true": F_x_w[0] + F_x_w[1], "F_x_r_true": F_x_w[2] + F_x_w[3],
            "F_y_f_true": F_y_w[0] + F_y_w[1], "F_y_r_true": F_y_w[2] + F_y_w[3],
            "F_z_fl_true": F_z[0], "F_z_fr_true": F_z[1], "F_z_rl_true": F_z[2], "F_z_rr_true": F_z[3],
        }
        states = {
            "speed": math.hypot(v_x, v_y), "side_slip": math.atan2(v_y, max(abs(v_x), 1e-6)),
            "roll_angle": phi, "pitch_angle": theta, "x_position": y[_I["X"]], "y_position": y[_I["Y"]],
            "yaw_angle": psi,
        }
        return dy, exact, truth, states

    # -- the steps of the derivative, per corner in the order fl, fr, rl, rr -----------------------

    def _wheel_velocities(self, delta: float, v_x, v_y, r, p_a):
        """(sin, cos) of each wheel's steering angle and its contact point's velocity along and across
        the wheel [m/s]: the body's motion at the wheel, and the axle's roll rate p_a [rad/s] about its
        joint h_rc above the ground, which moves the contact point sideways at h_rc p_a."""
        s_d, c_d = math.sin(delta), math.cos(delta)
        sin_w, cos_w = np.array([s_d, s_d, 0.0, 0.0]), np.array([c_d, c_d, 1.0, 1.0])
        v_cx, v_cy = v_x - r * self.y_t, v_y + r * self.x + self.h_rc * p_a
        return sin_w, cos_w, v_cx * cos_w + v_cy * sin_w, -v_cx * sin_w + v_cy * cos_w

    def _tyre_speeds(self, sin_w, cos_w, v_x, v_y, r):
        """Each tyre's contact speed along its wheel [m/s] (KAPPA's order): twin tyres, a twin spacing apart on
        one hub, roll at one speed while their contacts move at v -+ r s / 2."""
        at = TYRE_POSITION
        return (v_x - r * self.tyre_y) * cos_w[at] + (v_y + r * self.x[at]) * sin_w[at]

    def _vertical_forces(self, distance, v_x, z_a, w_a, phi_a, p_a, z_s, w_s, phi, p_rate, theta, q, axle_roll):
        """Tyre loads F_z [N] from the road and the axles; air-spring and total suspension forces
        minus their preloads [N]; anti-roll bar moments on the front and rear axle [N.m]."""
        wheelbase = self.truck.vehicle.wheelbase
        s_axle = np.array([distance, distance, distance - wheelbase, distance - wheelbase])
        (h_l, h_r), (dh_l, dh_r) = self.road.height_and_slope(s_axle[[0, 2]], s_axle[[0, 2]])
        road = np.array([h_l[0], h_r[0], h_l[1], h_r[1]])
        road_rate = np.array([dh_l[0], dh_r[0], dh_l[1], dh_r[1]]) * v_x
        tyre_compression = road - (z_a + self.y_t * phi_a)
        tyre_rate = road_rate - (w_a + self.y_t * p_a)
        F_z = np.maximum(self.F_z0 + self.k_t * tyre_compression + self.c_t * tyre_rate, 0.0)
        spring = (z_a + self.y_s * phi_a) - (z_s + self.y_s * phi - self.x * theta)
        spring_rate = (w_a + self.y_s * p_a) - (w_s + self.y_s * p_rate - self.x * q)
        dF_spring = self.k_s * spring                 # air-spring force minus preload [N]
        dF_susp = dF_spring + self.c_s * spring_rate  # total suspension force minus preload [N]
        arb = self.k_arb * (phi - axle_roll)          # N.m, on the axle
        return F_z, dF_spring, dF_susp, arb

    def _tyre_forces(self, F_z, kappa, alpha, sin_w, cos_w):
        """Tyre forces per wheel position [N]: in the wheel frame (F_x_w, F_y_w) and the body frame, each the sum
        of its tyres' (each tyre's own slip kappa, the position's alpha, its share of the load); and the yaw moment
        of the longitudinal forces at each tyre's contact [N.m]."""
        at = TYRE_POSITION
        F_x_t, F_y_t = self.truck.tyre.forces(F_z[at] * self.tyre_share, kappa, alpha[at])
        F_xb_t = F_x_t * cos_w[at] - F_y_t * sin_w[at]
        F_x_w, F_y_w = np.bincount(at, F_x_t, minlength=4), np.bincount(at, F_y_t, minlength=4)
        yaw_moment = -float(np.dot(self.tyre_y, F_xb_t))
        return F_x_w, F_y_w, F_x_w * cos_w - F_y_w * sin_w, F_x_w * sin_w + F_y_w * cos_w, yaw_moment

    def _wheel_spin(self, c: Commands, omega, kappa, alpha, F_z, F_x_w, v_tyre, v_long, v_lat):
        """Wheel torques [N.m] and the derivatives of the spin speeds and transient slips (kappa per tyre at its
        contact speed v_tyre, alpha per position)."""
        tyre = self.truck.tyre
        spin = np.tanh(omega / BRAKE_SPEED)
        T_wheel = np.array([c.T_drive_f, c.T_drive_f, c.T_drive_r, c.T_drive_r]) / 2.0 \
            - np.array([c.T_brake_f, c.T_brake_f, c.T_brake_r, c.T_brake_r]) / 2.0 * spin
        M_roll_res = tyre.rolling_resistance * F_z * self.r_w * spin
        omega_dot = (T_wheel - self.r_w * F_x_w - M_roll_res) / self.I_w
        sigma_x = tyre.longitudinal_relaxation_length(F_z[TYRE_POSITION] * self.tyre_share)  # m, at each tyre's load
        sigma_y = tyre.relaxation_length_lateral
        kappa_dot = ((omega[TYRE_POSITION] * self.r_w[TYRE_POSITION] - v_tyre) - np.abs(v_tyre) * kappa) / sigma_x
        alpha_dot = (v_lat - np.abs(v_long) * alpha) / sigma_y
        return T_wheel, omega_dot, kappa_dot, alpha_dot

    def _body_accelerations(self, v_x, phi, theta, dF_susp, arb, F_xb, F_yb, yaw_moment, axle_moments):
        """Planar motion coupled with roll and pitch of the sprung mass and the axles' roll: (a_p, phi'',
        (phi_af'', phi_ar''), a_px, theta'', dr/dt, z_s'')."""
        p = self.truck.plant
        drag = 0.5 * p.air_density * p.CdA * v_x * abs(v_x)
        M_roll = float(np.dot(self.y_s, dF_susp)) - arb.sum()
        M_pitch = -float(np.dot(self.x, dF_susp))
        m_s, h = self.m_s, self.h_s
        a_p, phi_dd, phi_af_dd, phi_ar_dd = self._roll_inverse @ np.array(
            [F_yb.sum(), m_s * GRAVITY * h * phi + M_roll, axle_moments[0], axle_moments[1]])
        a_px, theta_dd = self._pitch_inverse @ np.array([F_xb.sum() - drag, m_s * GRAVITY * h * theta + M_pitch])
        r_dot = (float(np.dot(self.x, F_yb)) + yaw_moment) / self.truck.vehicle.I_z
        return a_p, phi_dd, np.array([phi_af_dd, phi_ar_dd]), a_px, theta_dd, r_dot, dF_susp.sum() / m_s

    def _axle_heave_and_roll_moments(self, F_z, dF_susp, F_yb, arb):
        """Heave accelerations of the front and rear axle z_a'' [m/s2], and the roll moments on them about
        their CGs [N.m] from the tyres, springs, dampers and bars (the joint's inertial share is in the
        roll mass matrix)."""
        v = self.truck.vehicle
        F_y_axle = np.array([F_yb[0] + F_yb[1], F_yb[2] + F_yb[3]])
        dF_z = F_z - self.F_z0
        h_rc = np.array([v.h_rc_f, v.h_rc_r])
        z_a_dd = (dF_z[[0, 2]] + dF_z[[1, 3]] - dF_susp[[0, 2]] - dF_susp[[1, 3]]) / np.array([v.m_a_f, v.m_a_r])
        roll_tyres = self.y_t * F_z
        roll_springs = self.y_s * dF_susp
        moments = (roll_tyres[[0, 2]] + roll_tyres[[1, 3]] - roll_springs[[0, 2]] - roll_springs[[1, 3]]
                   + h_rc * F_y_axle + arb)
        return z_a_dd, moments

    # -- integration -------------------------------------------------------------------------

    def step(self, h: float, commands: Commands) -> None:
        """Advance by h [s] with RK4 sub-steps of at most max_substep, commands held."""
        if h <= 0.0:
            return
        n = max(1, math.ceil(h / self.max_substep - 1e-9))
        if n > MAX_SUBSTEPS:
            raise ValueError(f"a step of {h:g} s needs {n:g} RK4 sub-steps of at most max_substep = "
                             f"{self.max_substep:g} s, more than {MAX_SUBSTEPS}: take shorter communication steps")
        dt = h / n
        y = self.state
        f = self.derivative
        for _ in range(n):
            k1 = f(y, commands)
            k2 = f(y + 0.5 * dt * k1, commands)
            k3 = f(y + 0.5 * dt * k2, commands)
            k4 = f(y + dt * k3, commands)
            y = y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if not np.isfinite(y).all():
            raise FloatingPointError(f"plant state not finite at t = {self.time + h:g} s")
        self.state = y
        self.time += h

    def measure(self, commands: Commands):
        """(exact estimator inputs, true forces, plotted states) at the current state."""
        _, exact, truth, states = self.derivative(self.state, commands, outputs=True)
        return exact, truth, states
