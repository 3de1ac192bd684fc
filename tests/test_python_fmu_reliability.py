"""The Python FMUs refuse what a careless host does, by name, instead of failing later or silently.

(Calls that used to crash the host are in test_guard_reliability.py, each in a child process.)
"""

from __future__ import annotations

import math

import pytest

from harness.fmu_runner import FmuInstance, FmuRunError


@pytest.fixture(params=["estimator_fmu", "plant_fmu"])
def fmu(request):
    instance = FmuInstance(request.getfixturevalue(request.param), "careless")
    yield instance
    instance.close()


def error_messages(fmu: FmuInstance) -> list[str]:
    return [message for _, status, _, message in fmu.log.messages if status == "error"]


def test_setting_an_output_is_an_error_naming_it(fmu):
    output = fmu.names("output")[0]
    fmu.initialise(0.0, 1.0)
    with pytest.raises(FmuRunError, match="status 3"):
        fmu.writer([output])([1.0])
    assert any(f"'{output}' is an output: it cannot be set" in m for m in error_messages(fmu))


def test_a_fixed_parameter_cannot_change_after_initialisation(fmu):
    name = next(n for n in fmu.names("parameter") if fmu.variables[n].type == "Real")
    fmu.initialise(0.0, 1.0)
    before = fmu.reader([name])()
    with pytest.raises(FmuRunError, match="status 3"):
        fmu.writer([name])([before[0] * 1.01])
    assert any(f"parameter '{name}' is fixed: set it before fmi2ExitInitializationMode" in m
               for m in error_messages(fmu))
    assert fmu.reader([name])() == before  # the value the model runs with, not the refused one
    fmu.call(fmu.slave.reset)  # fmi2Reset: settable again
    fmu.call(fmu.slave.setupExperiment, None, 0.0, 1.0)
    fmu.call(fmu.slave.enterInitializationMode)
    fmu.writer([name])([before[0] * 1.01])
    assert fmu.reader([name])() == [before[0] * 1.01]


@pytest.mark.parametrize("value", [math.inf, math.nan, 1e300])
def test_a_plant_command_that_is_not_finite_or_beyond_its_limit_is_refused(plant_fmu, value):
    fmu = FmuInstance(plant_fmu, "commands")
    try:
        fmu.initialise(0.0, 1.0)
        fmu.writer(["steering_cmd"])([value])
        with pytest.raises(FmuRunError, match="status 3"):
            fmu.do_step(0.0, 0.01)
        assert any("input 'steering_cmd'" in m and "is not finite or beyond its limit 1.2 rad" in m
                   for m in error_messages(fmu))
    finally:
        fmu.close()


def test_a_plant_step_too_long_for_its_sub_steps_is_refused_not_a_hang(plant_fmu):
    fmu = FmuInstance(plant_fmu, "long step")
    try:
        fmu.initialise(0.0, 1e300, {"max_substep": 1e-5})
        with pytest.raises(FmuRunError, match="status 3"):
            fmu.do_step(0.0, 10.0)
        assert any("needs 1e+06 RK4 sub-steps" in m and "take shorter communication steps" in m
                   for m in error_messages(fmu))
    finally:
        fmu.close()
