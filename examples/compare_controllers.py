"""The paper's comparison: its VS-NMPC against the classical moment IBVS.

Runs the coastline study with each controller over several seeds (waves,
shoreline shape, textures and noise differ per seed), in parallel
processes, and reports per controller the mean, standard deviation,
minimum and maximum of the absolute errors over the second half of each
run (centroid along u and v [px], normalised area, angle [deg]), as the
paper's statistics figure, plus the controller's own computation time.
Writes comparison.json and comparison.png to the output folder.

The classical alternative is the image-moment IBVS law of Tahri and
Chaumette (the law the paper's image-moment NMPC reference builds on):
see systems/moments_ibvs.py.

Examples:
    python examples/compare_controllers.py
    python examples/compare_controllers.py --seeds 0 1 2 --duration 15
"""

import argparse
import json
import multiprocessing
import pathlib
import sys

import numpy as np

CONTROLLERS = ("vs_nmpc", "moments_ibvs")
ERRORS = (
    ("centroid_u", "centroid u [px]"),
    ("centroid_v", "centroid v [px]"),
    ("area", "normalised area [-]"),
    ("angle", "angle [deg]"),
)


def run_one(task):
    """One seeded run in its own process; returns its error statistics."""
    controller, seed, duration, overrides = task
    from control.config import STATS_FIELDS
    from diagrams.coastline import MakeCoastlineTrackingDiagram
    from diagrams.scenario_io import LoadScenario, overrides_to_yaml
    from diagrams.simulation import RunScenario

    SOLVE_TIME = STATS_FIELDS.index("solve_time")

    scenario = LoadScenario(
        data=overrides_to_yaml(
            [f"controller={controller}", f"seed={seed}", f"duration={duration!r}"]
            + overrides
        )
    )
    built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
    result = RunScenario(built, scenario, progress=False)
    second_half = result.times >= 0.5 * result.times[-1]
    row = {"controller": controller, "seed": seed, "termination": result.termination}
    for name, _ in ERRORS:
        values = np.abs(getattr(result.errors, name)[second_half])
        row[name] = float(np.nanmean(values))
    row["solve_time_median"] = float(np.median(result.mpc_stats[:, SOLVE_TIME]))
    row["solve_time_p99"] = float(np.percentile(result.mpc_stats[:, SOLVE_TIME], 99))
    row["success_fraction"] = float(np.mean(result.mpc_stats[:, 0]))
    return row


def summarise(rows):
    """Mean, std, min and max over seeds of each per-run mean error."""
    table = {}
    for controller in CONTROLLERS:
        mine = [r for r in rows if r["controller"] == controller]
        if not mine:
            continue
        stats = {}
        for name in [n for n, _ in ERRORS] + ["solve_time_median", "solve_time_p99"]:
            values = np.array([r[name] for r in mine])
            stats[name] = {
                "mean": float(values.mean()),
                "std": float(values.std()),
                "min": float(values.min()),
                "max": float(values.max()),
            }
        table[controller] = stats
    return table


def plot(table, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(ERRORS), figsize=(13, 3.8))
    for ax, (name, label) in zip(axes, ERRORS, strict=True):
        for i, controller in enumerate(table):
            s = table[controller][name]
            ax.bar(
                i,
                s["mean"],
                yerr=s["std"],
                capsize=6,
                label=controller,
                color=["black", "tab:blue"][i],
            )
            ax.plot([i, i], [s["min"], s["max"]], "o", color="grey", ms=4)
        ax.set_xticks(range(len(table)), list(table), rotation=15)
        ax.set_title(label)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(
        "coastline tracking: mean |error| over the second half of each "
        "run (bar: mean +- std over seeds; dots: min, max)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--duration", type=float, default=20.0, help="[s] a run")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override for every run; repeatable",
    )
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument(
        "--output-dir", type=pathlib.Path, default=pathlib.Path("output/comparison")
    )
    args = parser.parse_args(argv)
    tasks = [
        (c, seed, args.duration, args.set) for c in CONTROLLERS for seed in args.seeds
    ]
    # IPOPT's linear solvers are not thread-safe: runs are processes.
    with multiprocessing.get_context("spawn").Pool(args.processes) as pool:
        rows = pool.map(run_one, tasks)
    table = summarise(rows)
    args.output_dir.mkdir(parents=True, exist_ok=True)
    (args.output_dir / "comparison.json").write_text(
        json.dumps({"runs": rows, "summary": table}, indent=2) + "\n"
    )
    plot(table, args.output_dir / "comparison.png")
    print(
        f"{len(args.seeds)} seeds x {args.duration:g} s, coastline; "
        "mean |error| over each run's second half, then over seeds:"
    )
    print("| controller | quantity | mean | std | min | max |")
    print("|---|---|---|---|---|---|")
    for controller, stats in table.items():
        for name, label in ERRORS + (
            ("solve_time_median", "solve time median [s]"),
            ("solve_time_p99", "solve time p99 [s]"),
        ):
            s = stats[name]
            print(
                f"| {controller} | {label} | {s['mean']:.4g} | {s['std']:.3g} | "
                f"{s['min']:.4g} | {s['max']:.4g} |"
            )
    failed = [r for r in rows if r["termination"] != "completed"]
    for r in failed:
        print(f"run {r['controller']} seed {r['seed']}: {r['termination']}")
    print(
        f"wrote {args.output_dir / 'comparison.json'}, "
        f"{args.output_dir / 'comparison.png'}"
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
