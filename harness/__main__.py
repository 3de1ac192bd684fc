"""Command line of the harness: `python -m harness <command>`.

  paper            the paper's scenario through the estimator FMU (SPEC 7): error tables,
                   plots and floors; exit status 1 if a floor is missed
  native           the paper's floors through dist/TruckWithEstimator.ssp in the native
                   host ecos (truck-fmu-host); exit status 1 if a floor is missed
  run              one manoeuvre through the plant and estimator FMUs: results and plots
  report           every manoeuvre, truck and observer: tables, plots and the summary
  discretisation   errors of each discretisation at 1, 5 and 10 ms (core, no FMU)
  signals          which sensor signal limits the estimate (core co-simulation, no FMU)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m harness", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    paper = commands.add_parser("paper", help="the paper's scenario through the estimator FMU")
    paper.add_argument("--fmu", type=Path, default=Path("dist/ContactForceEstimator.fmu"))
    paper.add_argument("--out", type=Path, default=Path("results/paper_scenario"))
    paper.add_argument("--step", type=float, action="append", help="communication step [s] (repeatable)")
    paper.add_argument("--observer", action="append", help="configuration name (repeatable)")
    paper.add_argument("--plant", type=Path, default=Path("dist/TruckPlant.fmu"),
                       help="also run the floor configurations through this plant FMU (if it exists)")
    native = commands.add_parser("native", help="the paper's floors through the .ssp in ecos")
    native.add_argument("--ssp", type=Path, default=Path("dist/TruckWithEstimator.ssp"))
    native.add_argument("--out", type=Path, default=Path("results/native_host"))
    for name, text in (("run", "one manoeuvre through the plant and estimator FMUs"),
                       ("report", "all manoeuvres, trucks and observers")):
        sub = commands.add_parser(name, help=text)
        sub.add_argument("--plant", type=Path, default=Path("dist/TruckPlant.fmu"))
        sub.add_argument("--fmu", type=Path, default=Path("dist/ContactForceEstimator.fmu"))
        sub.add_argument("--step", type=float, default=0.01, help="communication step [s] (default 0.01)")
        sub.add_argument("--sensors", choices=["ideal", "realistic"], default="realistic")
        sub.add_argument("--scenario", action="append", help="scenario name (repeatable; run: exactly one)")
        sub.add_argument("--vehicle", action="append", help="road_truck_18t or mining_truck_76t (repeatable)")
        sub.add_argument("--out", type=Path, default=Path("results/report"))
        if name == "run":
            sub.add_argument("--observer", action="append", help="observer of observers.toml (repeatable)")
    signals = commands.add_parser("signals", help="which signal limits the estimate (core)")
    signals.add_argument("--observer", default="super_twisting_tuned")
    signals.add_argument("--out", type=Path, default=Path("results/signal_study"))
    study = commands.add_parser("discretisation", help="discretisation errors at 1, 5, 10 ms (core)")
    study.add_argument("--out", type=Path, default=Path("results/discretisation"))
    args = parser.parse_args(argv)
    if args.command == "paper":
        from .paper_validation import main as paper_main
        return paper_main(args.fmu, args.out, args.step, args.observer,
                          args.plant if args.plant.is_file() else None)
    if args.command == "native":
        from .paper_validation import run_native
        return 0 if run_native(args.ssp, args.out)[1] else 1
    if args.command in ("run", "report"):
        from . import report
        if args.command == "report":
            return report.main(args.plant, args.fmu, args.out, args.step, args.sensors, args.scenario, args.vehicle)
        if not args.scenario or len(args.scenario) != 1:
            parser.error("run needs exactly one --scenario")
        observers = report.load_observers()
        if args.observer:
            unknown = set(args.observer) - set(observers)
            if unknown:
                parser.error(f"unknown observers {sorted(unknown)}; known: {sorted(observers)}")
            observers = {k: observers[k] for k in args.observer}
        for vehicle in args.vehicle or ["road_truck_18t"]:
            errors = report.run_one(args.plant, args.fmu, args.scenario[0], vehicle, observers, args.step,
                                    args.sensors, args.out)
            print(errors[["observer", "force", "max_abs_error_N", "rms_error_N", "rms_normalised"]].to_string(
                index=False))
            print(f"written: {args.out / args.scenario[0] / vehicle}")
        return 0
    if args.command == "signals":
        from .signal_study import main as signals_main
        return signals_main(args.out, args.observer)
    from .discretisation_study import main as study_main
    return study_main(args.out)


if __name__ == "__main__":
    sys.exit(main())
