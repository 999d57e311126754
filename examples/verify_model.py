"""Checks the paper's claims on the model and prints the verification report.

The report (also written as Markdown to OUTPUT_DIR/verification_report.md,
with the long derived expressions beside it) names the configuration it
checks, defines every symbol it uses, then gives:

1. g(x~; s) derived with pydrake.symbolic for N = 3..8 vertices and compared
   entry by entry with the closed forms and with the printed matrix;
2. Lemma 2's L_f, Lemma 3's L_F and Lemma 4's lower bound against sampled
   lower bounds and interval-certified upper bounds on boxes of states;
3. Lemma 1's prediction error bound and the feasibility bound on the
   disturbance, measured in NMPC closed loops with a bounded target motion;
4. the plant + cascaded PID linearised at hover (and with symbolic mass
   and inertia), J* along the NMPC loops against Lemma 5, and Assumption 2
   with an IBVS local controller (sampling and a sum-of-squares program).

What it checks: with --scenario, a coastline scenario's NMPC (`mpc`), its
altitude as the depth, its camera's intrinsics, its vehicle and PID; with
--config, a YAML file of `VerificationConfig` fields (`mpc:`, `depth:`,
...); with neither, the NMPC's `MpcConfig` defaults.

Examples:
    python examples/verify_model.py --quick
    python examples/verify_model.py --scenario scenarios/coastline_ipopt.yaml
    python examples/verify_model.py --output-dir /tmp/verify --seed 1
"""

import argparse
import pathlib
import time

from pydrake.common.yaml import yaml_load_typed

from analysis.config import VerificationConfig
from analysis.markdown import render_markdown, side_files
from analysis.report import ReportOptions, run_verification
from diagrams.scenario_io import LoadScenario
from diagrams.scenarios import CoastlineTrackingScenario

REPORT_NAME = "verification_report.md"


def _configuration(args) -> VerificationConfig:
    """The configuration the flags name."""
    if args.scenario is not None:
        scenario = LoadScenario(
            filename=args.scenario, scenario_type=CoastlineTrackingScenario
        )
        return VerificationConfig.from_coastline_scenario(
            scenario, f"the coastline scenario {args.scenario}"
        )
    if args.config is not None:
        defaults = VerificationConfig(name=f"the VerificationConfig file {args.config}")
        return yaml_load_typed(
            schema=VerificationConfig, filename=str(args.config), defaults=defaults
        )
    return VerificationConfig()


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--output-dir",
        type=pathlib.Path,
        default=pathlib.Path("output/verification"),
        help=f"folder for {REPORT_NAME} and its side files, created if missing "
        "(default: %(default)s)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="a small configuration (fewer samples and runs) that takes seconds "
        "(default: off, the full study)",
    )
    source = parser.add_mutually_exclusive_group()
    source.add_argument(
        "--scenario",
        type=pathlib.Path,
        help="a coastline scenario YAML (CoastlineTrackingScenario) to check "
        "(default: none, the MpcConfig defaults)",
    )
    source.add_argument(
        "--config",
        type=pathlib.Path,
        help="a VerificationConfig YAML to check "
        "(default: none, the MpcConfig defaults)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of every draw (default: %(default)s)"
    )
    parser.add_argument(
        "--solver",
        choices=("ipopt", "rti"),
        help="NMPC solver of the closed loops (default: ipopt, rti with --quick)",
    )
    args = parser.parse_args(argv)

    config = _configuration(args)
    options = ReportOptions.quick() if args.quick else ReportOptions()
    options.seed = args.seed
    if args.solver:
        options.nmpc_solver = args.solver
    start = time.perf_counter()
    report = run_verification(config, options)
    elapsed = time.perf_counter() - start
    text = render_markdown(report)
    print(text)
    args.output_dir.mkdir(parents=True, exist_ok=True)
    for name, content in side_files(report).items():
        (args.output_dir / name).write_text(content)
    path = args.output_dir / REPORT_NAME
    path.write_text(text)
    print(f"Report written to {path} ({elapsed:.1f} s).")


if __name__ == "__main__":
    main()
