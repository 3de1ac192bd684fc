"""The signal table: every estimator input and output, its unit and meaning (docs/method.md 6.1).

This is the one place where the names of the signals are written down. The estimator core,
both FMUs (the plant outputs every estimator input under the same name, and the true forces
as `<force>_true`) and both model descriptions read them from here, so the public contract
of section 6 cannot drift between them.
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class Signal:
    """One scalar signal: FMU variable name, SI unit (FMI unit name) and description.

    `limit` is the largest magnitude a working sensor can deliver [unit]; an input beyond it
    (a CAN error code, a unit mix-up) is treated like a non-finite one.
    """

    name: str
    unit: str
    description: str
    limit: float = float("inf")
    display_unit: str = ""  # the unit hosts show, if not the default of `fmi.DEFAULT_DISPLAY_UNITS`


# Inputs, in the order the core expects them (section 6.1). Units are SI (section 2). The last
# field is the plausibility limit |value| <= limit of a working sensor.
INPUTS: tuple[Signal, ...] = (
    Signal("delta", "rad", "Road-wheel steering angle of the front axle, positive to the left", 3.2),
    Signal("T_f", "N.m", "Net wheel torque of the front axle about the spin axis (drive +, brake -)", 1e6),
    Signal("T_r", "N.m", "Net wheel torque of the rear axle about the spin axis (drive +, brake -)", 1e6),
    Signal("yaw_rate", "rad/s", "Yaw rate, positive counter-clockwise seen from above (left turn)", 10.0, "deg/s"),
    Signal("omega_f", "rad/s", "Mean wheel spin speed of the front axle", 500.0, "rpm"),
    Signal("omega_r", "rad/s", "Mean wheel spin speed of the rear axle", 500.0, "rpm"),
    Signal("a_x", "m/s2", "Longitudinal acceleration at the CG, body frame, gravity removed", 50.0),
    Signal("a_y", "m/s2", "Lateral acceleration at the CG, body frame, gravity removed", 50.0),
    Signal("F_s_fl", "N", "Air-spring force front left (pressure x effective area), positive in compression", 1e7),
    Signal("F_s_fr", "N", "Air-spring force front right (pressure x effective area), positive in compression", 1e7),
    Signal("F_s_rl", "N", "Air-spring force rear left (pressure x effective area), positive in compression", 1e7),
    Signal("F_s_rr", "N", "Air-spring force rear right (pressure x effective area), positive in compression", 1e7),
    Signal("a_z_f", "m/s2", "Vertical (hop) acceleration of the front axle, positive up, gravity removed", 500.0),
    Signal("a_z_r", "m/s2", "Vertical (hop) acceleration of the rear axle, positive up, gravity removed", 500.0),
    Signal("a_phi_f", "rad/s2", "Roll acceleration of the front axle, positive about +x (left side up)", 1000.0),
    Signal("a_phi_r", "rad/s2", "Roll acceleration of the rear axle, positive about +x (left side up)", 1000.0),
)

# The eight contact forces (section 1), in the order the core returns them.
FORCES: tuple[Signal, ...] = (
    Signal("F_x_f", "N", "Total longitudinal tyre force of the front axle, wheel frame, traction positive"),
    Signal("F_x_r", "N", "Total longitudinal tyre force of the rear axle, wheel frame, traction positive"),
    Signal("F_y_f", "N", "Total lateral tyre force of the front axle, wheel frame, positive to the left"),
    Signal("F_y_r", "N", "Total lateral tyre force of the rear axle, wheel frame, positive to the left"),
    Signal("F_z_fl", "N", "Vertical force of the front-left wheel, positive upward on the tyre (a load)"),
    Signal("F_z_fr", "N", "Vertical force of the front-right wheel, positive upward on the tyre (a load)"),
    Signal("F_z_rl", "N", "Vertical force of the rear-left wheel, positive upward on the tyre (a load)"),
    Signal("F_z_rr", "N", "Vertical force of the rear-right wheel, positive upward on the tyre (a load)"),
)

# Real-valued diagnostics: the observers' derivative estimates (section 4).
DERIVATIVES: tuple[Signal, ...] = (
    Signal("yaw_acceleration_est", "rad/s2", "Observer estimate of d(yaw_rate)/dt"),
    Signal("omega_f_dot_est", "rad/s2", "Observer estimate of d(omega_f)/dt"),
    Signal("omega_r_dot_est", "rad/s2", "Observer estimate of d(omega_r)/dt"),
)

# Real-valued diagnostics: the body parameters the payload adaptation uses (section 5.5).
ADAPTED: tuple[Signal, ...] = (
    Signal("m_est", "kg", "Total mass the estimator uses (payload adaptation; the parameter m when off)"),
    Signal("l_f_est", "m", "Distance CG to front axle the estimator uses (payload adaptation; l_f when off)"),
    Signal("I_z_est", "kg.m2", "Yaw inertia the estimator uses (payload adaptation; I_z when off)"),
)

INPUT_NAMES: tuple[str, ...] = tuple(s.name for s in INPUTS)
FORCE_NAMES: tuple[str, ...] = tuple(s.name for s in FORCES)
DERIVATIVE_NAMES: tuple[str, ...] = tuple(s.name for s in DERIVATIVES)
ADAPTED_NAMES: tuple[str, ...] = tuple(s.name for s in ADAPTED)

INPUT_LIMITS: tuple[float, ...] = tuple(s.limit for s in INPUTS)

# Plausibility of the estimates (docs/method.md section 5.4): no axle can push harder than a
# friction coefficient of FRICTION_LIMIT times LOAD_FACTOR times its static load, no wheel carry
# more than LOAD_FACTOR times its static load (either sign). Both generous: a limit is a
# failure detector, not a model.
FRICTION_LIMIT = 1.5  # -, above any tyre-road peak friction coefficient
LOAD_FACTOR = 3.0     # -, dynamic over static load


class Status:
    """Bits of the integer diagnostic output `estimator_status` (0: all estimates valid).

    The policy for bad input (docs/method.md section 5.4): the FMU never stops on a bad sample and
    never outputs a non-finite force. It holds the last valid estimate of the forces that
    the bad signal feeds, sets the bit below, and logs a warning naming the signal when the
    condition starts and an info message when it ends.
    """

    INPUT_NOT_FINITE = 1
    """An input is NaN, infinite or beyond its limit: the sample is skipped, forces are held."""
    STEERING_OUT_OF_RANGE = 2
    """|delta| >= delta_max (cos(delta) -> 0): lateral and vertical forces are held."""
    STANDSTILL = 4
    """Wheel speeds below v_standstill: F_x from m a_x split by static axle load."""
    STRAIGHT_LINE_PAPER_MODE = 8
    """lateral_mode 1 ('paper') with |delta| < delta_min: lateral forces set to zero."""
    OBSERVER_NOT_SLIDING = 16
    """At least one observer is not on its sliding surface (start-up, transient)."""
    PARAMETER_ERROR = 32
    """A parameter is out of range: fmi2ExitInitializationMode returns fmi2Error, the estimator does not run."""
    FORCE_IMPLAUSIBLE = 64
    """A force is beyond what the vehicle can carry (FRICTION_LIMIT, LOAD_FACTOR): output, not valid."""

    INVALID = INPUT_NOT_FINITE | STEERING_OUT_OF_RANGE | OBSERVER_NOT_SLIDING | PARAMETER_ERROR | FORCE_IMPLAUSIBLE
    """Bits that make `estimate_valid` false (a force is held, stale, not yet converged or implausible)."""
    LOGGED = (INPUT_NOT_FINITE, STEERING_OUT_OF_RANGE, STANDSTILL, STRAIGHT_LINE_PAPER_MODE)
    """Bits whose start the FMUs log as a warning naming the signal, and whose end as info."""

    DESCRIPTIONS: dict[int, str] = {
        INPUT_NOT_FINITE: "input not finite or beyond its physical limit, all forces held",
        STEERING_OUT_OF_RANGE: "steering beyond delta_max, lateral and vertical forces held",
        STANDSTILL: "standstill, longitudinal forces from m*a_x split by static load",
        STRAIGHT_LINE_PAPER_MODE: "paper mode below delta_min, lateral forces set to zero",
        OBSERVER_NOT_SLIDING: "observer not sliding (converging)",
        PARAMETER_ERROR: "parameter out of range, estimator disabled",
        FORCE_IMPLAUSIBLE: "a force beyond the vehicle's physical limits (friction, load), not valid",
    }

    @classmethod
    def describe(cls, status: int) -> str:
        """Human-readable list of the bits set in `status`."""
        if status == 0:
            return "ok"
        return "; ".join(text for bit, text in cls.DESCRIPTIONS.items() if status & bit)
