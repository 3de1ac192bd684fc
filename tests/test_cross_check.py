"""The fmi-cross-check folders written by the build: FMPy's validation of the layout, then a
re-simulation of each FMU (as an importing tool of the cross-check runs it) against its
`_ref.csv`, which the pure-Python cores computed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.cross_check import validate_result
from fmpy.cross_check.validate_vendor_repo import read_csv, validate_test_fmu
from fmpy.util import read_ref_opt_file

from fmu_build.cross_check import TOOL, write_cross_check
from fmu_build.documentation import PLATFORM
from fmu_build.reference_results import RELATIVE_TOLERANCE
from truck_contract import __version__

FILES = ("{m}.fmu", "{m}_in.csv", "{m}_ref.csv", "{m}_ref.opt", "ReadMe.md")


@pytest.fixture(scope="module")
def folders(tmp_path_factory, estimator_fmu, plant_fmu) -> dict[str, Path]:
    written = write_cross_check(tmp_path_factory.mktemp("cross-check"), estimator_fmu, plant_fmu)
    return {folder.name: folder for folder in written}


def resimulate(folder: Path):
    model = folder.name
    options = read_ref_opt_file(str(folder / f"{model}_ref.opt"))
    reference = read_csv(str(folder / f"{model}_ref.csv"))
    result = simulate_fmu(str(folder / f"{model}.fmu"), start_time=options["StartTime"],
                          stop_time=options["StopTime"], step_size=options["StepSize"],
                          output_interval=options["StepSize"], input=read_csv(str(folder / f"{model}_in.csv")),
                          output=list(reference.dtype.names[1:]), relative_tolerance=options["RelTol"])
    return options, reference, result


@pytest.mark.parametrize("model", ["ContactForceEstimator", "TruckPlant"])
def test_layout_passes_fmpys_cross_check_validation(folders, model):
    folder = folders[model]
    assert folder.parts[-7:] == ("fmus", "2.0", "cs", PLATFORM, TOOL, __version__, model)
    assert sorted(p.name for p in folder.iterdir()) == sorted(f.format(m=model) for f in FILES)
    assert validate_test_fmu(str(folder)) == []


def test_plant_resimulation_matches_its_reference(folders):
    options, reference, result = resimulate(folders["TruckPlant"])
    assert validate_result(result, reference, options["StartTime"], options["StopTime"]) is None
    assert result.size == reference.size
    for name in reference.dtype.names[1:]:  # the same computation: to the references' tolerance
        np.testing.assert_allclose(result[name], reference[name], rtol=0.0,
                                   atol=RELATIVE_TOLERANCE * np.abs(reference[name]).max(), err_msg=name)
    assert reference["F_y_f_true"][-1] > 5000.0  # the truck does turn


def test_estimator_resimulation_matches_its_reference(folders):
    options, reference, result = resimulate(folders["ContactForceEstimator"])
    # FMPy's band check of the cross-check rules
    assert validate_result(result, reference, options["StartTime"], options["StopTime"]) is None
    # and exactly: FMPy records after fmi2DoStep(t_k, h), before setting the inputs of t_k+1,
    # so at t_k+1 it records the estimate for t_k (the reference's row k); row 0 is t_0's.
    assert result.size == reference.size
    for name in reference.dtype.names[1:]:
        scale = np.abs(reference[name]).max()
        np.testing.assert_allclose(result[name][1:], reference[name][:-1], rtol=0.0, atol=1e-12 * scale,
                                   err_msg=name)
        assert result[name][0] == pytest.approx(reference[name][0], abs=1e-12 * scale)
