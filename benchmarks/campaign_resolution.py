"""How fast a campaign file resolves into its runs, before the first run starts.

    python benchmarks/campaign_resolution.py [--runs 20000] [--check]

Writes a campaign of `--runs` sensor-noise seeds (step steer, road truck, the FMU defaults) and
times `harness.campaign.spec.load_campaign` on it with the FMUs of `dist/` (build them first with
`python build_fmu.py`): every run checked, its estimator values resolved and its key hashed.
Prints the time and the cost per run; the floor is 0.1 ms per run (10^5 runs in 10 s, 20,000 in
2 s): `--check` exits 1 above it.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from harness.campaign.spec import load_campaign  # noqa: E402

FLOOR_MS = 0.1  # ms per run


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20000, help="runs (seeds) in the campaign (default: %(default)s)")
    parser.add_argument("--check", action="store_true", help=f"exit status 1 above {FLOOR_MS} ms per run")
    args = parser.parse_args(argv)
    seeds = ", ".join(str(seed) for seed in range(1, args.runs + 1))
    with tempfile.TemporaryDirectory() as folder:
        file = Path(folder) / "seeds.toml"
        file.write_text(f'description = "resolution benchmark"\n[axes]\nscenarios = ["step_steer"]\n'
                        f'vehicles = ["road_truck_18t"]\nsensor_seeds = [{seeds}]\n')
        started = time.perf_counter()
        campaign = load_campaign(file, ROOT / "dist" / "TruckPlant.fmu", ROOT / "dist" / "ContactForceEstimator.fmu")
        seconds = time.perf_counter() - started
    per_run = seconds / len(campaign.runs) * 1e3
    met = per_run <= FLOOR_MS
    print(f"{len(campaign.runs)} runs resolved in {seconds:.2f} s: {per_run:.3f} ms per run "
          f"(floor {FLOOR_MS} ms: {'met' if met else 'missed'})")
    return 1 if args.check and not met else 0


if __name__ == "__main__":
    sys.exit(main())
