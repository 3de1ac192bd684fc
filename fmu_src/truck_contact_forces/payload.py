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

from typing import Annotated, NamedTuple

from truck_contract.algebra import branch, fmax, fmin, logical_and, select
from truck_contract.constants import GRAVITY
from truck_contract.vehicle import VehicleParameters
from truck_contract.vehicle_model import payload_changed_body, payload_changed_pitch_inertia

from .settings import PayloadAdaptation
from .tuning import INERTIA_FLOOR, MASS_RANGE, OFFSET_LIMIT


def static_axle_loads(vehicle: VehicleParameters) -> tuple[float, float]:
    """The parameters' static axle loads, front and rear [N]."""
    weight = vehicle.m * GRAVITY
    front_load = weight * vehicle.front_axle_share  # N
    return front_load, weight - front_load


def static_spring_loads(vehicle: VehicleParameters) -> tuple[float, float]:
    """The front and rear spring force sums [N] of the parameters' static axle loads."""
    front_load, rear_load = static_axle_loads(vehicle)
    return front_load - vehicle.m_a_f * GRAVITY, rear_load - vehicle.m_a_r * GRAVITY


def payload_roll_lever(vehicle: VehicleParameters, m: float) -> float:
    """Section 5.5: the sprung CG's height above the roll axis [m] at the weighed mass m [kg], `roll_lever` with
    the payload change dm = m - vehicle.m at `payload_roll_lever`: (m_s h_s + dm h_p) / (m_s + dm), m_s the
    parameters' sprung mass; at least 0; the parameter itself while nothing is weighed (dm = 0)."""
    v = vehicle
    change = m - v.m  # kg
    sprung = v.m - v.m_a_f - v.m_a_r  # kg
    lever = (sprung * v.roll_lever + change * v.payload_roll_lever) / (sprung + change)
    return select(change == 0.0, v.roll_lever, select(lever > 0.0, lever, 0.0))


class PayloadState(NamedTuple):
    """The body parameters the reconstruction uses, adapted to the measured spring forces (section 5.5);
    `payload_start` gives the state before the first sample."""

    m: Annotated[float, "kg"] = 0.0
    l_f: Annotated[float, "m"] = 0.0
    l_r: Annotated[float, "m"] = 0.0
    I_z: Annotated[float, "kg.m2"] = 0.0
    spring_front: Annotated[float, "N"] = 0.0   # averaged front spring force sum
    spring_rear: Annotated[float, "N"] = 0.0    # averaged rear spring force sum
    averaged_time: Annotated[float, "s"] = 0.0  # steady driving averaged so far (at most the time constant)


def payload_start(vehicle: VehicleParameters) -> PayloadState:
    """The parameters' values, before anything is weighed."""
    v = vehicle
    return PayloadState(v.m, v.l_f, v.l_r, v.I_z, *static_spring_loads(v), 0.0)


def payload_axle_loads(b: PayloadState, vehicle: VehicleParameters) -> tuple[float, float]:
    """The front and rear axle loads [N] as weighed: the averaged spring forces plus the axles' weight."""
    return b.spring_front + vehicle.m_a_f * GRAVITY, b.spring_rear + vehicle.m_a_r * GRAVITY


def payload_update(b: PayloadState, h: float, a_x: float, spring_front: float, spring_rear: float,
                   vehicle: VehicleParameters, adaptation: PayloadAdaptation) -> PayloadState:
    """One sample h [s] after the last: a_x [m/s2], the front and rear spring force sums [N]; the averaging
    time constant and the steady-driving bound are `adaptation.payload_time_constant` [s] and
    `adaptation.payload_a_x_max` [m/s2] (`settings.PayloadAdaptation`)."""
    v = vehicle
    mass = (spring_front + spring_rear) / GRAVITY + v.m_a_f + v.m_a_r  # kg, this sample's weighing

    def averaged():
        averaged_time = fmin(b.averaged_time + h, adaptation.payload_time_constant)
        weight = h / averaged_time
        front = b.spring_front + weight * (spring_front - b.spring_front)
        rear = b.spring_rear + weight * (spring_rear - b.spring_rear)
        front_load, rear_load = front + v.m_a_f * GRAVITY, rear + v.m_a_r * GRAVITY  # N
        total = front_load + rear_load             # N
        wheelbase = v.l_f + v.l_r
        m = total / GRAVITY
        l_f = wheelbase * rear_load / total
        mass_change = m - v.m
        offset = branch(mass_change != 0.0, lambda: m * (l_f - v.l_f) / mass_change, lambda: 0.0)
        offset = fmax(-OFFSET_LIMIT * wheelbase, fmin(OFFSET_LIMIT * wheelbase, offset))
        inertia = payload_changed_body(v.m, v.l_f, v.I_z, mass_change, v.l_f + offset, v.payload_gyration_radius)[2]
        return PayloadState(m, l_f, wheelbase - l_f, fmax(inertia, INERTIA_FLOOR * v.I_z), front, rear, averaged_time)

    steady = logical_and(logical_and(h > 0.0, abs(a_x) <= adaptation.payload_a_x_max),
                         logical_and(spring_front > 0.0, spring_rear > 0.0))
    plausible = logical_and(MASS_RANGE[0] * v.m <= mass, mass <= MASS_RANGE[1] * v.m)
    return branch(logical_and(steady, plausible), averaged, lambda: b)


def payload_lever(b: PayloadState, vehicle: VehicleParameters) -> float:
    """The sprung CG's height above the roll axis [m] at the adapted payload (section 5.5): `payload_roll_lever`
    at the weighed mass."""
    return payload_roll_lever(vehicle, b.m)


def payload_pitch_inertia(b: PayloadState, vehicle: VehicleParameters) -> float:
    """The sprung body's pitch inertia [kg.m2] at the adapted payload (section 5.7): `I_y_s`, changed as I_z
    is (`payload_changed_pitch_inertia`), at least INERTIA_FLOOR of it; 0 if `I_y_s` is 0 (the body's pitch
    left out)."""
    v = vehicle
    return select(v.I_y_s > 0.0, fmax(payload_changed_pitch_inertia(v.I_y_s, v.I_z, b.I_z), INERTIA_FLOOR * v.I_y_s),
                  0.0)
