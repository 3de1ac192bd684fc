"""The Modelica Association's fmi-cross-check layout for both FMUs (an exporting tool's share).

For each FMU, `write_cross_check(root, ...)` writes
`<root>/fmus/2.0/cs/linux64/truck-contact-forces/<version>/<Model>/` with `<Model>.fmu`,
`<Model>_in.csv` (inputs), `<Model>_ref.csv` (reference outputs), `<Model>_ref.opt` (start,
stop, step, tolerance) and `ReadMe.md`. Both FMUs run with their default parameters (the
road truck), as an importing tool of the cross-check runs them.

The inputs and references are the committed `cross_check` cases of `reference_results`
(computed once by the pure-Python cores, reviewed, and compared with the FMUs in the tests),
not regenerated here: a change of the numbers shows as a change of those files.
"""

from __future__ import annotations

import importlib.metadata
import shutil
import sys
from pathlib import Path

from truck_contract import __version__

from .documentation import PLATFORM
from .reference_results import PLANT_REFERENCE_OUTPUTS, ReferenceCase

TOOL = "truck-contact-forces"
REL_TOL = 1e-4  # the cross-check's relative tolerance, -

README = """# {model} {version} (truck-contact-forces)

{summary}

- Exported by the truck-contact-forces build (`build_fmu.py`, pythonfmu {pythonfmu} with the
  project's native guard), FMI 2.0 Co-Simulation, linux64.
- The FMU runs Python inside the importing tool: see `documentation/externalDependencies.txt`
  in the FMU (CPython {python} as a shared library, numpy; the plant also pandas).
- Default parameters. `{model}_in.csv`: {inputs}. `{model}_ref.csv`: {reference}, computed
  by the project's pure-Python core and committed as a reviewed reference (not by the FMU).
- {timing}
"""


def _write_model(folder: Path, fmu: Path, case: ReferenceCase, text: dict) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    model = folder.name
    settings = case.settings
    shutil.copy2(fmu, folder / f"{model}.fmu")
    shutil.copy2(case.folder / f"{case.name}_in.csv", folder / f"{model}_in.csv")
    shutil.copy2(case.folder / f"{case.name}_ref.csv", folder / f"{model}_ref.csv")
    (folder / f"{model}_ref.opt").write_text(
        f"StartTime, {settings['start_time']!r}\nStopTime, {settings['stop_time']!r}\n"
        f"StepSize, {settings['step_size']!r}\nRelTol, {REL_TOL!r}\n")
    (folder / "ReadMe.md").write_text(README.format(
        model=model, version=__version__, pythonfmu=importlib.metadata.version("pythonfmu"),
        python=f"{sys.version_info.major}.{sys.version_info.minor}", **text))
    return folder


def write_cross_check(root: Path, estimator_fmu: Path, plant_fmu: Path) -> list[Path]:
    """Write both model folders under `root` (e.g. dist/cross-check); return them."""
    base = Path(root) / "fmus" / "2.0" / "cs" / PLATFORM / TOOL / __version__
    plant = _write_model(base / "TruckPlant", plant_fmu, ReferenceCase("TruckPlant", "cross_check"), {
        "summary": "Reference two-axle truck (road truck 18 t) with Magic Formula tyres, for validating "
                   "the contact-force estimator.",
        "inputs": "the driver's commands, a drive torque ramped in over 0.5 s and a steering ramp to "
                  "0.03 rad between 1 and 2 s",
        "reference": ", ".join(PLANT_REFERENCE_OUTPUTS),
        "timing": "Outputs after fmi2DoStep(t, h) are those at t + h (no direct feedthrough)."})
    estimator_case = ReferenceCase("ContactForceEstimator", "cross_check")
    estimator = _write_model(base / "ContactForceEstimator", estimator_fmu, estimator_case, {
        "summary": "Virtual sensor of the eight tyre contact forces of a two-axle truck.",
        "inputs": "the 16 measured signals of the TruckPlant run of this folder's sibling",
        "reference": "the eight forces, each row the estimate for that row's inputs",
        "timing": "Direct feedthrough: the outputs read after setting the inputs of time t are the "
                  "estimate for t. A master that records after fmi2DoStep(t, h), before setting the "
                  "inputs of t + h, records at t + h the estimate for t (one step late); with the "
                  f"{estimator_case.settings['step_size']:g} s step the reference band of the cross-check "
                  "rules covers it."})
    return [plant, estimator]
