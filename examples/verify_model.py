"""Checks the paper's claims on the model and prints the verification report.

The report (also written as Markdown to OUTPUT_DIR/verification_report.md):

1. g(x~; s) derived with pydrake.symbolic for N = 3..8 vertices and compared
   entry by entry with the closed forms and with the printed matrix;
2. Lemma 2's L_f, Lemma 3's L_F and Lemma 4's lower bound against sampled
   lower bounds and interval-certified upper bounds on boxes of states;
3. Lemma 1's prediction error bound and the feasibility bound on the
   disturbance, measured in NMPC closed loops with a bounded target motion;
4. the plant + cascaded PID linearised at hover (and with symbolic mass
   and inertia), J* along the NMPC loops against Lemma 5, and Assumption 2
   with an IBVS local controller (sampling and a sum-of-squares program).

The weights and limits are the NMPC's (`MpcConfig`), optionally loaded
from a YAML file of `VerificationConfig` fields (`mpc:`, `depth:`, ...).

Examples:
    python examples/verify_model.py --quick
    python examples/verify_model.py --output-dir /tmp/verify --seed 1
"""

from __future__ import annotations

import argparse
import pathlib
import time

from pydrake.common.yaml import yaml_load_typed

from analysis.config import VerificationConfig
from analysis.report import ReportOptions, build_report


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--output-dir",
        type=pathlib.Path,
        default=pathlib.Path("verification_output"),
        help="folder for verification_report.md (created if missing)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="a small configuration (fewer samples and runs) that takes seconds",
    )
    parser.add_argument("--config", type=pathlib.Path, help="VerificationConfig YAML")
    parser.add_argument("--seed", type=int, default=0, help="seed of every draw")
    parser.add_argument(
        "--solver",
        choices=("ipopt", "rti"),
        help="NMPC solver of the closed loops (default: ipopt; rti with --quick)",
    )
    args = parser.parse_args(argv)

    config = (
        yaml_load_typed(
            schema=VerificationConfig,
            filename=str(args.config),
            defaults=VerificationConfig(),
        )  # fmt: skip
        if args.config
        else VerificationConfig()
    )
    options = ReportOptions.quick() if args.quick else ReportOptions()
    options.seed = args.seed
    if args.solver:
        options.nmpc_solver = args.solver
    start = time.perf_counter()
    report, _ = build_report(config, options)
    elapsed = time.perf_counter() - start
    print(report)
    args.output_dir.mkdir(parents=True, exist_ok=True)
    path = args.output_dir / "verification_report.md"
    path.write_text(report)
    print(f"Report written to {path} ({elapsed:.1f} s).")


if __name__ == "__main__":
    main()
