"""The README is a front page that tells the truth: short, no development diary, its commands and
examples run as written.

- README.md has at most 300 lines; no diary words in it or in docs/;
- `.ci/run` runs the README's test command as written;
- the FMPy examples run as written (each in a child process, on the FMUs the session built): the
  plant's writes `drive.csv`, the native estimator's reads it and prints a finite force;
- the `paper` preset as the README writes it is presets.toml's, and run as written on the paper's
  scenario (native FMU, 1 ms) it meets the paper's floors as `python -m harness paper` checks them.
"""

from __future__ import annotations

import dataclasses
import math
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
DIARY = re.compile(r"(?i)\b(this stop|last stop|stops ago|the stop before|this round|last round|two stops|"
                   r"at the end of this)\b")


def test_the_readme_is_a_front_page():
    assert len(README.splitlines()) <= 300
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        found = DIARY.findall(path.read_text())
        assert not found, f"{path.relative_to(ROOT)}: diary words {sorted(set(found))}"


def readme_commands() -> list[str]:
    """The indented command lines of the section "Two commands, from a fresh clone"."""
    section = README.split("## Two commands, from a fresh clone")[1].split("\n## ")[0]
    return [line.strip() for line in section.splitlines() if line.startswith("    ") and line.strip()]


def test_ci_runs_the_readmes_test_command():
    commands = readme_commands()
    assert len(commands) == 2 and commands[1].endswith("python -m pytest")
    assert commands[1] in (ROOT / ".ci" / "run").read_text()
    assert all(c.startswith("python3 -m venv .venv && . .venv/bin/activate && tools/install-system-packages")
               for c in commands)


def test_the_fmpy_examples_run_as_written(native_fmu, plant_fmu, tmp_path):
    plant_example, estimator_example = None, None
    for block in re.findall(r"```python\n(.*?)```", README, re.S):
        if "TruckPlant.fmu" in block:
            plant_example = block
        elif "ContactForceEstimatorNative.fmu" in block:
            estimator_example = block
    assert plant_example and estimator_example
    (tmp_path / "dist").mkdir()
    for fmu in (native_fmu, plant_fmu):
        shutil.copy(fmu, tmp_path / "dist" / fmu.name)
    for example in (plant_example, estimator_example):
        done = subprocess.run([sys.executable, "-c", example], cwd=tmp_path, capture_output=True, text=True,
                              timeout=300)
        assert done.returncode == 0 and "Warning" not in done.stdout + done.stderr, done.stdout + done.stderr
    force, valid = done.stdout.split()
    assert math.isfinite(float(force)) and valid == "True"


def readme_paper_preset() -> dict:
    """The parameter values the README gives for the preset `paper` (its indented line)."""
    section = README.split("The paper's own set-up is the preset `paper`")[1]
    line = next(line.strip() for line in section.splitlines() if line.startswith("    "))
    return tomllib.loads(f"preset = {{ {line} }}")["preset"]


def test_the_readmes_paper_preset_reproduces_the_paper_check(native_fmu):
    from harness.fmu_runner import run_estimator_fmu
    from harness.metrics import error_table
    from harness.paper_validation import PAPER_OBSERVER, check_floors, load_configuration
    from truck_contract.signals import FORCE_NAMES
    from truck_contract.vehicle import load_vehicle_parameters
    from truck_plant.prescribed_forces import PaperScenario, generate

    presets = tomllib.loads((ROOT / "fmu_src" / "truck_contact_forces" / "presets.toml").read_text())
    values = readme_paper_preset()
    assert values == presets["paper"]["parameters"]
    config = load_configuration()
    vehicle = load_vehicle_parameters(config["vehicle"])
    step = config["communication_steps"][0]
    signals = generate(PaperScenario(), step, vehicle)
    estimate = run_estimator_fmu(native_fmu, signals, {**dataclasses.asdict(vehicle), **values})
    table = error_table(estimate, signals, FORCE_NAMES, t_from=config["settle_time"])
    paper = config["observers"][PAPER_OBSERVER]  # the configuration with the paper's floors
    verdicts = check_floors("README's paper preset", paper, step, table)
    assert verdicts and all(ok for ok, _ in verdicts), verdicts
    # to round-off: the paper's check measures 0.02 N at most after 1 s, where its floors are 10 and 15 N
    assert table["max_abs_error_N"].max() < 0.1, table


def test_the_methods_table_of_tuning_constants_is_the_codes():
    import ast
    import importlib
    method = (ROOT / "docs" / "method.md").read_text()
    section = method.split("### 6.5 Tuning constants")[1].split("\n## ")[0]
    rows = [line for line in section.splitlines() if line.startswith("| `")]
    assert len(rows) >= 20
    listed = {row.strip("|").split("|")[0].strip().strip("`") for row in rows}
    from truck_contact_forces import tuning
    assert {name for name in vars(tuning) if name.isupper()} <= listed  # every tuning constant
    for row in rows:
        name, value, module = [cell.strip().strip("`") for cell in row.strip("|").split("|")[:3]]
        number = value if value.startswith("(") else value.split()[0]
        assert getattr(importlib.import_module(module), name) == ast.literal_eval(number), (name, value, module)
