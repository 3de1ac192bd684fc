"""The FMUs and the .ssp outside FMPy: in ecos (a C++ host, through `truck-fmu-host`) and in
libcosim (Open Simulation Platform), against the FMPy harness on the same scenario and step."""

from __future__ import annotations

import json
import shlex
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy.ssp.ssd import read_ssd

from fmu_build.native_guard import compile_guard
from fmu_build.ssp import PARAMETER_SET, write_ssp
from harness import native_host
from harness.cosim import estimates_of, run_cosimulation
from harness.paper_validation import PAPER_OBSERVER, load_configuration
from harness.scenario import paper_manoeuvre
from truck_contract.codes import PlantMode, SensorProfile
from truck_contract.signals import FORCE_NAMES, INPUT_NAMES

STEP = 1e-3       # s, the paper's step
DURATION = 2.0    # s
# ecos writes its CSV with 6 decimals: agreement "to round-off" is half the last digit, plus
# double round-off (1e-12 relative) from step sizes computed as differences of times.
CSV_ROUND_OFF = 0.5e-6  # N
RELATIVE_ROUND_OFF = 1e-12


@pytest.fixture(scope="module", params=["TruckWithEstimator", "TruckWithNativeEstimator"])
def system(request, tmp_path_factory, plant_fmu) -> Path:
    """Both systems: with the Python estimator, and with the native one (same connections and set)."""
    estimator = request.getfixturevalue("estimator_fmu" if request.param == "TruckWithEstimator" else "native_fmu")
    return write_ssp(tmp_path_factory.mktemp("ssp") / f"{request.param}.ssp", plant_fmu, estimator)


@pytest.fixture(scope="module")
def harness_run(estimator_fmu, plant_fmu) -> pd.DataFrame:
    """The same system through the FMPy harness: the paper's set-up, default (paper) gains."""
    observer = load_configuration()["observers"][PAPER_OBSERVER]["parameters"]
    frame = run_cosimulation(plant_fmu, estimator_fmu, paper_manoeuvre(duration=DURATION), {"paper": observer},
                             step=STEP, sensors=SensorProfile.IDEAL, plant_mode=PlantMode.PRESCRIBED_FORCES)
    return estimates_of(frame, "paper").set_index("time")


def host(*arguments: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "harness.native_host", *arguments], capture_output=True,
                          text=True, cwd=cwd, timeout=600)


def test_ssp_names_both_fmus_connections_and_parameters(system):
    with zipfile.ZipFile(system) as archive:
        estimator = "ContactForceEstimatorNative.fmu" if "Native" in system.name else "ContactForceEstimator.fmu"
        assert {"SystemStructure.ssd", "resources/TruckPlant.fmu", f"resources/{estimator}"} <= set(archive.namelist())
        ssd = archive.read("SystemStructure.ssd").decode()
    for name in INPUT_NAMES:
        assert (f'startElement="plant" startConnector="{name}" endElement="estimator" '
                f'endConnector="{name}"') in ssd
    assert f'name="{PARAMETER_SET}"' in ssd and '<ssv:String value="mining_truck_76t"' in ssd
    description = read_ssd(str(system), validate=True)  # the SSP 1.0 schema
    assert [e.name for e in description.system.elements] == ["plant", "estimator"]
    assert len(description.system.connections) == len(INPUT_NAMES)


def test_env_command_finds_this_python(system, tmp_path):
    done = host("env", str(system), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    exports = dict(shlex.split(line)[1].split("=", 1) for line in done.stdout.splitlines())
    assert Path(exports["LD_PRELOAD"]).is_file() and "libpython3" in exports["LD_PRELOAD"]
    assert exports["PYTHONHOME"] == sys.base_prefix
    assert str(Path(np.__file__).resolve().parents[1]) in exports["PYTHONPATH"].split(":")


def test_ssp_in_ecos_agrees_with_the_fmpy_harness(system, harness_run, tmp_path):
    done = host("simulate", str(system), "--step-size", str(STEP), "--stop-time", str(DURATION),
                "--parameter-set", PARAMETER_SET, "--output-dir", str(tmp_path), cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    csv = pd.read_csv(tmp_path / f"{system.stem}.csv", skipinitialspace=True)
    csv.columns = [c.strip() for c in csv.columns]
    ecos = csv.set_index("time")
    assert len(ecos) == len(harness_run) == round(DURATION / STEP) + 1
    np.testing.assert_allclose(ecos.index.to_numpy(), harness_run.index.to_numpy(), atol=1e-12)
    # Same coupling: ecos transfers the plant's outputs at t_k to the estimator before reading
    # its outputs; the plant's outputs do not depend on inputs at t_k (no feedthrough), and the
    # estimator evaluates its feedthrough when read. So the rows are the same samples.
    for name in FORCE_NAMES:
        expected = harness_run[name].to_numpy()
        difference = np.abs(ecos[f"estimator::{name}[REAL]"].to_numpy() - expected)
        assert difference.max() <= CSV_ROUND_OFF + RELATIVE_ROUND_OFF * np.abs(expected).max(), name
    assert harness_run["F_z_fl"].abs().max() > 1e5  # real forces, not zeros


def test_ssp_in_libcosim_agrees_with_the_fmpy_harness(system, harness_run, tmp_path):
    # libcosim's step is an integer number of nanoseconds. Run in its own process: libcosim
    # unpacks and keeps the FMUs loaded for the life of the process.
    script = tmp_path / "run_libcosim.py"
    script.write_text(textwrap.dedent(f"""
        import json
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        log_output_level(CosimLogLevel.WARNING)
        step_ns = {round(STEP * 1e9)}
        execution = CosimExecution.from_ssp_file({str(system)!r}, step_size=step_ns)
        observer = CosimObserver.create_last_value()
        execution.add_observer(observer)
        estimator = execution.slave_index_from_instance_name("estimator")
        reference = {{v.name.decode(): v.reference for v in execution.slave_variables(estimator)}}
        forces = [reference[n] for n in {list(FORCE_NAMES)!r}]
        rows = []
        for k in range({round(DURATION / STEP)}):
            execution.step()
            rows.append(observer.last_real_values(estimator, forces))
        with open("forces.json", "w") as out:
            json.dump(rows, out)
    """))
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    rows = np.array(json.loads((tmp_path / "forces.json").read_text()))
    # libcosim's observer reads the outputs right after fmi2DoStep(t_k, h), before it passes
    # the plant's new outputs on; the estimator's outputs then still hold its estimate for the
    # inputs of t_k (its documented timing). So row k, read at (k + 1) h, is the sample of t_k:
    # a one-step read delay of the observer, not a different coupling. Double round-off only
    # (libcosim counts time in integer nanoseconds).
    expected = harness_run[list(FORCE_NAMES)].to_numpy()[:-1]
    np.testing.assert_allclose(rows, expected, rtol=0.0, atol=RELATIVE_ROUND_OFF * np.abs(expected).max())


def test_single_fmu_in_ecos_and_a_python_that_cannot_start_is_reported(estimator_fmu, tmp_path, monkeypatch,
                                                                       capsys):
    assert native_host.simulate(estimator_fmu, 0.01, 0.2, tmp_path) == 0
    assert (tmp_path / "ContactForceEstimator.csv").is_file()
    broken = native_host.python_environment()
    broken["PYTHONHOME"] = str(tmp_path / "no-python-here")
    monkeypatch.setattr(native_host, "python_environment", lambda requirements=(): broken)
    assert native_host.simulate(estimator_fmu, 0.01, 0.2, tmp_path / "broken") == 1
    out = capsys.readouterr()
    assert "FMU error: Python 3." in out.out and "could not start" in out.out
    assert "Set PYTHONHOME to the prefix of a Python" in out.out
    assert "1 FMU error message(s)" in out.err


def test_launcher_refuses_a_missing_file_and_a_foreign_python(tmp_path, estimator_fmu):
    done = host("simulate", str(tmp_path / "missing.ssp"), cwd=tmp_path)
    assert done.returncode == 2 and "missing.ssp: no such file" in done.stderr
    with pytest.raises(native_host.NativeHostError, match=r"built for Python 2\.7; this is Python 3\."):
        native_host.python_environment([("Old.fmu", "2.7", [])])


def test_a_missing_libpython_is_reported_through_the_fmi_log(estimator_fmu, tmp_path):
    # The real guard, compiled to look for a library that does not exist, in a copy of the FMU,
    # run by ecos without LD_PRELOAD: instantiate must fail with a message, not silently.
    guard = compile_guard(tmp_path / "ContactForceEstimator.so", soname="libpython-missing.so.1.0",
                                       libdir=str(tmp_path / "nowhere"))
    broken = tmp_path / "ContactForceEstimator.fmu"
    with zipfile.ZipFile(estimator_fmu) as source, zipfile.ZipFile(broken, "w") as target:
        for item in source.infolist():
            if item.filename != "binaries/linux64/ContactForceEstimator.so":
                target.writestr(item, source.read(item.filename))
        target.write(guard, "binaries/linux64/ContactForceEstimator.so")
    done = subprocess.run([str(native_host.ecos_executable()), "simulate", "--path", str(broken), "--stepSize",
                           "0.01", "--stopTime", "0.05", "--logLevel", "debug"], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120, env={"PATH": "/usr/bin:/bin"})
    output = done.stdout + done.stderr
    assert "fmi2Error this FMU runs Python 3." in output and "cannot load libpython-missing.so.1.0" in output
    assert "start the host with LD_PRELOAD=/path/to/libpython-missing.so.1.0" in output


def test_launcher_names_what_this_python_lacks(monkeypatch):
    with pytest.raises(native_host.NativeHostError, match="cannot import: pip install no_such_package_xyz"):
        native_host.python_environment([("X.fmu", "", [("no_such_package_xyz", "1.0")])])
    real = native_host.sysconfig.get_config_var
    missing = {"LIBDIR": "/nonexistent", "INSTSONAME": "libpython-none.so.1.0", "LDLIBRARY": "libpython-none.so"}
    monkeypatch.setattr(native_host.sysconfig, "get_config_var", lambda name: missing.get(name, real(name)))
    with pytest.raises(native_host.NativeHostError, match="has no shared library libpython-none.so.1.0"):
        native_host.python_environment()
