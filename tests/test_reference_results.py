"""The committed reference results (tests/reference_results/) hold: cores and real FMUs agree.

A failure here means the numbers changed. If the change is meant, rewrite the references with
`python -m fmu_build.reference_results --update` and review the diff in the same commit.
"""

from __future__ import annotations

import pytest

from fmu_build.reference_results import CASES, RELATIVE_TOLERANCE, ReferenceCase, differences, run_core
from harness.fmu_runner import FmuInstance, run_estimator_fmu
from truck_plant.prescribed_forces import PaperScenario, generate

ESTIMATOR_CASES = [case for case in CASES if case.model == "ContactForceEstimator"]
PLANT_CASES = [case for case in CASES if case.model == "TruckPlant"]


def worst(diffs: dict[str, float]) -> tuple[str, float]:
    column = max(diffs, key=diffs.get)
    return column, diffs[column]


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c.model}-{c.name}")
def test_the_cores_reproduce_the_committed_references(case):
    column, difference = worst(differences(case.reference(), run_core(case)))
    assert difference <= RELATIVE_TOLERANCE, f"{case.model}/{case.name}: {column} differs by {difference:.3g} of peak"


@pytest.mark.parametrize("case", ESTIMATOR_CASES, ids=lambda c: c.name)
def test_the_estimator_fmu_reproduces_the_committed_references(case, estimator_fmu):
    result = run_estimator_fmu(estimator_fmu, case.inputs(), case.start_values)
    column, difference = worst(differences(case.reference(), result))
    assert difference <= RELATIVE_TOLERANCE, f"{case.name}: {column} differs by {difference:.3g} of peak"


@pytest.mark.parametrize("case", PLANT_CASES, ids=lambda c: c.name)
def test_the_plant_fmu_reproduces_the_committed_references(plant_fmu, case):
    commands, reference = case.inputs(), case.reference()
    fmu = FmuInstance(plant_fmu, "plant")
    try:
        names = [c for c in commands.columns if c != "time"]
        write, read = fmu.writer(names), fmu.reader(list(reference.columns[1:]))
        fmu.initialise(case.settings["start_time"], case.settings["stop_time"], case.start_values)
        rows = commands[names].to_numpy().tolist()
        recorded = [read()]
        for k, t in enumerate(commands["time"].to_numpy()[:-1]):
            write(rows[k])
            fmu.do_step(t, case.settings["step_size"])
            recorded.append(read())
    finally:
        fmu.close()
    result = reference.copy()
    result[reference.columns[1:]] = recorded
    column, difference = worst(differences(reference, result))
    assert difference <= RELATIVE_TOLERANCE, f"{column} differs by {difference:.3g} of peak"


def test_the_paper_scenario_generator_reproduces_its_committed_signals():
    case = ReferenceCase("ContactForceEstimator", "paper_scenario")
    inputs = case.inputs()
    settings = case.settings
    generated = generate(PaperScenario(duration=settings["stop_time"]), settings["step_size"])
    column, difference = worst(differences(inputs, generated))
    assert difference <= RELATIVE_TOLERANCE, f"{column} differs by {difference:.3g} of peak"
