"""`python -m reference_exudyn convergence [--scenario FILE.toml] [--out results/exudyn_convergence]`:
the mesh and time-step convergence study of the Exudyn reference on the paper case (issue 3), which
fixed its default discretization, or on a scenario file. Runs and natural frequencies are commands of the project's CLI
(`flex3rrr run ... --model exudyn-ancf`, `flex3rrr frequencies ... --model exudyn-ancf`).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m reference_exudyn", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p_c = sub.add_parser("convergence", help="mesh and time-step convergence study (the paper case, or --scenario)")
    p_c.add_argument("--scenario", default=None, help="a scenario file (default: the paper case)")
    p_c.add_argument("--out", default="results/exudyn_convergence")
    args = parser.parse_args(argv)
    from reference_exudyn.convergence import main as convergence_main

    convergence_main(Path(args.out), None if args.scenario is None else Path(args.scenario))
    return 0


if __name__ == "__main__":
    sys.exit(main())
