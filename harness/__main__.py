"""Command line of the harness: `python -m harness <command>`.

  paper            the paper's scenario through the estimator FMU (SPEC 7): error tables,
                   plots and floors; exit status 1 if a floor is missed
  discretisation   errors of each discretisation at 1, 5 and 10 ms (core, no FMU)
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
    study = commands.add_parser("discretisation", help="discretisation errors at 1, 5, 10 ms (core)")
    study.add_argument("--out", type=Path, default=Path("results/discretisation"))
    args = parser.parse_args(argv)
    if args.command == "paper":
        from .paper_validation import main as paper_main
        return paper_main(args.fmu, args.out, args.step, args.observer)
    from .discretisation_study import main as study_main
    return study_main(args.out)


if __name__ == "__main__":
    sys.exit(main())
