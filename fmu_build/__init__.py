"""The build: from the cores and wrappers in `fmu_src/` to the FMUs, the SSP and the cross-check.

One module per job, each importable on its own (the harness imports nothing from here):

- `recipes`: what goes into each FMU (script, packages, variable table, requirements);
- `model_description`: completes pythonfmu's `modelDescription.xml` (units, display units,
  output dependencies, InitialUnknowns);
- `documentation`: `documentation/index.html` and `externalDependencies.txt`;
- `native_guard`: compiles the Python FMUs' binaries (the guard, and the Python slave behind it);
- `archive`: builds one FMU (pythonfmu's archive, then the above), and validates it with FMPy;
- `native_tables`, `equations`, `native_fmu`: the native estimator FMU (C), its tables generated from the
  contract and its equations from the Python source (CasADi);
- `ssp`: `TruckWithEstimator.ssp` and `TruckWithNativeEstimator.ssp` (SSP 1.0), `paper` parameter set;
- `reference_results`: the committed reference results (`tests/reference_results/`);
- `cross_check`: the fmi-cross-check folders, from the committed reference results.

`python build_fmu.py` (its `build_all`) runs them all.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FMU_SRC = ROOT / "fmu_src"
DIST = ROOT / "dist"


class BuildError(RuntimeError):
    """An FMU could not be built or failed validation."""
