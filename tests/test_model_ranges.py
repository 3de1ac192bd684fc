"""The min and max a host sees (FMI 2.0 section 2.2.7) are the ranges the declarations give.

Read from the three built model descriptions: every parameter's range is its field's
(`truck_contract.parameter_fields`), every input's its plausibility limit, `estimator_status`
holds the status bits, and no other variable has a min or max. The rule for what an inclusive
min cannot say exactly: a strict bound (> minimum) and a `zero_means` field (0, or >= minimum)
get the closed interval around their admissible values; the check still refuses the bound
itself and the gap, as the description says.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import pytest
from fmpy import read_model_description

from truck_contact_forces.settings import GROUPS, PARAMETER_FIELDS, ObserverSettings
from truck_contract.fmi import FmuVariable
from truck_contract.parameter_fields import field_errors
from truck_contract.signals import INPUTS, Status
from truck_contract.vehicle import VehicleParameters, load_vehicle_parameters
from truck_plant.interface import COMMAND_LIMITS
from truck_plant.settings import PlantSettings

ROLL_CENTRES = ("h_rc_f", "h_rc_r")  # any negative FMU value: at the axle CG (interface.ROLL_CENTRE_AT_AXLE)


def declared_range(f: dataclasses.Field) -> tuple[float | None, float | None]:
    """The closed range of the field's admissible values, None for an infinite or no bound."""
    meta = f.metadata
    if meta["kind"] == "choice":
        codes = [member.value for member in meta["codes"]]
        return min(codes), max(codes)
    if meta["kind"] == "count":
        return meta["minimum"], meta["maximum"]
    if meta["kind"] != "quantity":
        return None, None
    lower = min(meta["minimum"], 0.0) if meta["zero_means"] else meta["minimum"]
    return (lower if math.isfinite(lower) else None, meta["maximum"] if math.isfinite(meta["maximum"]) else None)


def expected_ranges(parameter_fields, input_limits, extra=None) -> dict[str, tuple]:
    ranges = {name: (-limit, limit) for name, limit in input_limits.items()}
    for f in parameter_fields:
        lower, upper = declared_range(f)
        ranges[f.name] = (None if f.name in ROLL_CENTRES else lower, upper)
    return ranges | (extra or {})


ESTIMATOR_RANGES = expected_ranges((*dataclasses.fields(VehicleParameters), *PARAMETER_FIELDS.values()),
                                   {s.name: s.limit for s in INPUTS}, {"estimator_status": (0, sum(Status.DESCRIPTIONS))})
PLANT_RANGES = expected_ranges(dataclasses.fields(PlantSettings), COMMAND_LIMITS)


def described_ranges(fmu) -> dict[str, tuple]:
    """name: (min, max, start, type) of every variable, min and max as numbers (None: no attribute)."""
    number = lambda v, text: None if text is None else (int(text) if v.type == "Integer" else float(text))
    return {v.name: (number(v, v.min), number(v, v.max), v.start, v.type)
            for v in read_model_description(str(fmu)).modelVariables}


@pytest.mark.parametrize("fmu, expected", [("estimator_fmu", ESTIMATOR_RANGES), ("native_fmu", ESTIMATOR_RANGES),
                                           ("plant_fmu", PLANT_RANGES)])
def test_min_and_max_are_the_declared_ranges_and_hold_the_start(fmu, expected, request):
    described = described_ranges(request.getfixturevalue(fmu))
    assert set(expected) <= set(described)
    for name, (minimum, maximum, start, kind) in described.items():
        assert (minimum, maximum) == expected.get(name, (None, None)), name
        if kind in ("Real", "Integer") and start is not None:
            assert (minimum is None or minimum <= float(start)) and (maximum is None or float(start) <= maximum), name


def test_native_and_python_estimators_carry_the_same_ranges(estimator_fmu, native_fmu):
    ranges = lambda fmu: [(v.name, v.min, v.max) for v in read_model_description(str(fmu)).modelVariables]
    assert ranges(estimator_fmu) == ranges(native_fmu)
    assert any(maximum is not None for _, _, maximum in ranges(native_fmu))


@pytest.mark.parametrize("settings", [load_vehicle_parameters("road_truck_18t"), ObserverSettings(),
                                      *(group() for group in GROUPS.values()), PlantSettings()],
                         ids=lambda settings: type(settings).__name__)
def test_min_and_max_are_admissible_except_where_the_description_says(settings):
    """A host that keeps a parameter within min and max is refused only at a strict bound (text
    '> minimum') and, with zero_means, between 0 and the field's minimum (text '0 (...) or >= minimum')."""
    for f in dataclasses.fields(settings):
        if f.name in GROUPS:
            continue  # a group of fields: a case of its own
        meta, (lower, upper) = f.metadata, declared_range(f)

        def refused(value):
            changed = copy.copy(settings)
            object.__setattr__(changed, f.name, value)  # this field's check only, not the cross-field ones
            return bool(field_errors(changed))

        if upper is not None:
            assert not refused(upper), f.name
        if lower is None:
            continue
        strict = meta["kind"] == "quantity" and meta["strict"]
        assert refused(lower) == strict, f.name
        if strict:
            assert not refused(math.nextafter(lower, math.inf)), f.name
        if meta["kind"] == "quantity" and meta["zero_means"] and meta["minimum"] > 0.0:
            assert refused(meta["minimum"] / 2.0) and not refused(meta["minimum"]), f.name


def test_a_start_outside_its_range_is_refused_when_the_table_is_built():
    with pytest.raises(ValueError, match="start 7.0 outside its range"):
        FmuVariable("x", "Real", "parameter", "fixed", "m", "A length", 7.0, minimum=0.0, maximum=5.0)
    with pytest.raises(ValueError, match="Boolean has no min or max"):
        FmuVariable("b", "Boolean", "parameter", "fixed", "", "A switch", True, minimum=0)
