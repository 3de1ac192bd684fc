"""Payload adaptation, docs/method.md section 5.5: the body's mass, CG position and yaw inertia
from the sprung weight the air springs measure. No FMI.

The air springs carry the sprung mass: averaged over time, the spring forces of an axle plus
its unsprung weight are that axle's load, whatever the truck carries. From the front and rear
averages S_f, S_r [N]:

    m_est = (S_f + m_a_f g + S_r + m_a_r g) / g,    l_f_est = (l_f + l_r) (S_r + m_a_r g) / (m_est g),

and the yaw inertia follows from the change of mass dm = m_est - m placed where it moves the CG
to l_f_est (offset s = m_est (l_f_est - l_f) / dm behind the parameters' CG, bounded to half a
wheelbase), with its own yaw radius of gyration `payload_gyration_radius`:
I_z_est = I_z + dm (k^2 + m s^2 / m_est) (`truck_contract.vehicle_model.payload_changed_body`).

Averaging: over the time the truck has driven steadily (|a_x| <= `payload_a_x_max`: a longitudinal
acceleration moves load between the axles), growing from the first such sample up to
`payload_time_constant`, then with that time constant (a forgetting average). Before the first
steady sample the values are the parameters'. A sample whose spring forces cannot be a truck's
(an axle's springs pulling, a mass outside 0.2-5 times the parameter) is not used.
"""

from __future__ import annotations

from truck_contract.algebra import select
from truck_contract.constants import GRAVITY
from truck_contract.vehicle import VehicleParameters
from truck_contract.vehicle_model import payload_changed_body, payload_changed_pitch_inertia

MASS_RANGE = (0.2, 5.0)      # -, admissible m_est / m
OFFSET_LIMIT = 0.5           # -, |payload offset s| at most this share of the wheelbase
INERTIA_FLOOR = 0.1          # -, I_z_est at least this share of I_z


def static_spring_loads(vehicle: VehicleParameters) -> tuple[float, float]:
    """The front and rear spring force sums [N] of the parameters' static axle loads."""
    weight = vehicle.m * GRAVITY
    front_load = weight * vehicle.front_axle_share  # N
    return front_load - vehicle.m_a_f * GRAVITY, weight - front_load - vehicle.m_a_r * GRAVITY


def payload_roll_lever(vehicle: VehicleParameters, m: float) -> float:
    """Section 5.5: the sprung CG's height above the roll axis [m] at the weighed mass m [kg], `roll_lever` with
    the payload change dm = m - vehicle.m at `payload_roll_lever`: (m_s h_s + dm h_p) / (m_s + dm), m_s the
    parameters' sprung mass; at least 0; the parameter itself while nothing is weighed (dm = 0)."""
    v = vehicle
    change = m - v.m  # kg
    sprung = v.m - v.m_a_f - v.m_a_r  # kg
    lever = (sprung * v.roll_lever + change * v.payload_roll_lever) / (sprung + change)
    return select(change == 0.0, v.roll_lever, select(lever > 0.0, lever, 0.0))


class PayloadAdaptation:
    """m, l_f, l_r, I_z of the body (attributes, SI units) adapted to the measured spring forces."""

    def __init__(self, vehicle: VehicleParameters, time_constant: float, a_x_max: float) -> None:
        self.vehicle = vehicle
        self.time_constant = time_constant  # s
        self.a_x_max = a_x_max              # m/s2
        self.reset()

    def reset(self) -> None:
        """Back to the parameters' values."""
        v = self.vehicle
        self.m, self.l_f, self.l_r, self.I_z = v.m, v.l_f, v.l_r, v.I_z  # kg, m, m, kg.m2
        self.spring_front, self.spring_rear = static_spring_loads(v)  # N, average front and rear spring forces
        self.averaged_time = 0.0  # s, steady driving averaged so far (at most time_constant)

    def get_state(self) -> tuple:
        return (self.m, self.l_f, self.l_r, self.I_z, self.spring_front, self.spring_rear, self.averaged_time)

    def set_state(self, state: tuple) -> None:
        (self.m, self.l_f, self.l_r, self.I_z, self.spring_front, self.spring_rear, self.averaged_time) = state

    def axle_loads(self) -> tuple[float, float]:
        """The front and rear axle loads [N] as weighed: the averaged spring forces plus the axles' weight."""
        v = self.vehicle
        return self.spring_front + v.m_a_f * GRAVITY, self.spring_rear + v.m_a_r * GRAVITY

    def update(self, h: float, a_x: float, spring_front: float, spring_rear: float) -> None:
        """One sample h [s] after the last: a_x [m/s2], the front and rear spring force sums [N]."""
        v = self.vehicle
        if not (h > 0.0 and abs(a_x) <= self.a_x_max and spring_front > 0.0 and spring_rear > 0.0):
            return
        mass = (spring_front + spring_rear) / GRAVITY + v.m_a_f + v.m_a_r
        if not MASS_RANGE[0] * v.m <= mass <= MASS_RANGE[1] * v.m:
            return
        self.averaged_time = min(self.averaged_time + h, self.time_constant)
        weight = h / self.averaged_time
        self.spring_front += weight * (spring_front - self.spring_front)
        self.spring_rear += weight * (spring_rear - self.spring_rear)
        front_load, rear_load = self.axle_loads()  # N
        total = front_load + rear_load             # N
        wheelbase = v.l_f + v.l_r
        self.m = total / GRAVITY
        self.l_f = wheelbase * rear_load / total
        self.l_r = wheelbase - self.l_f
        mass_change = self.m - v.m
        offset = self.m * (self.l_f - v.l_f) / mass_change if mass_change != 0.0 else 0.0
        offset = max(-OFFSET_LIMIT * wheelbase, min(OFFSET_LIMIT * wheelbase, offset))
        inertia = payload_changed_body(v.m, v.l_f, v.I_z, mass_change, v.l_f + offset, v.payload_gyration_radius)[2]
        self.I_z = max(inertia, INERTIA_FLOOR * v.I_z)

    def roll_lever(self) -> float:
        """The sprung CG's height above the roll axis [m] at the adapted payload (section 5.5): `roll_lever` with the
        weighed payload change dm at `payload_roll_lever`, (m_s h_s + dm h_p) / (m_s + dm), m_s the parameters'
        sprung mass; at least 0; the parameter itself while nothing is weighed (dm = 0)."""
        return payload_roll_lever(self.vehicle, self.m)

    def pitch_inertia(self) -> float:
        """The sprung body's pitch inertia [kg.m2] at the adapted payload (section 5.7): `I_y_s`, changed as I_z
        is (`payload_changed_pitch_inertia`), at least INERTIA_FLOOR of it; 0 if `I_y_s` is 0 (the body's pitch
        left out)."""
        v = self.vehicle
        if not v.I_y_s > 0.0:
            return 0.0
        return max(payload_changed_pitch_inertia(v.I_y_s, v.I_z, self.I_z), INERTIA_FLOOR * v.I_y_s)
