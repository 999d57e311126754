"""The tuning study behind the coastline scenario's NMPC weights.

The paper's weights come from the authors' code, which predicts with a
0.001 s step; at this project's 0.05 s they make a far weaker controller.
With the stage cost weighted per unit time (``mpc.weighting=per_time``),
this study sweeps a grid around a base design on the default coastline and
ranks the candidates by one score (lower is better)::

    score = u / 10 px + area / 0.05 + angle / 2 deg + altitude / 0.5 m
            + hovers / 20 + 10 max(0, 0.9 - speed / forward speed)

over the seeds (mean |error| over each run's second half). The knobs: a
scale of the state weights Q and P, the horizon (at the same step, so a
longer horizon time) and the penalty on the twist's change. The authors'
weights (summed per step, no actuation model) are run alongside as the
reference.

With ``--calibration`` each candidate also flies with the extractor's
focal length 10 % short and 10 % long (the fault matrix's
``focal_error``), and the ranking is by the mean of the three conditions'
scores: a gain that holds nominally but not under a calibration error
of 10 % ranks below one that holds under both (docs/design.md, "Weights
per unit time"). Runs on the study runner (studies/), so a re-run in the same
folder runs nothing again; writes ``tuning.csv`` (one row per candidate),
``tuning.md`` and ``tuning.png``.

Examples:
    python examples/tune_coastline.py
    python examples/tune_coastline.py --seeds 0 1 2 3 --duration 30
    python examples/tune_coastline.py --calibration
"""

import argparse
import itertools
import sys

import numpy as np

from studies.cli import HelpFormatter, RunStudyRows, add_study_arguments
from studies.runner import PrepareSession
from studies.sessions import Session

# The base design: per unit time, the autopilot's lag in the prediction.
BASE_Q = np.array([52000.0, 1000.0, 2000.0, 7200.0])
BASE_R = [50.0, 1000.0, 2000.0, 50.0]
BASE = [
    "mpc.weighting=per_time",
    f"mpc.R={BASE_R}",
    "mpc.actuation_time_constant=0.5",
    "mpc.recovery=true",
    "mpc.angle_error=angle",
]
# The authors' weights, summed per step, with the kinematic model.
AUTHORS = [
    "mpc.weighting=per_step",
    "mpc.Q=[650.0, 650.0, 1.0, 180.0]",
    "mpc.P=[650.0, 650.0, 1.0, 180.0]",
    "mpc.R=[5.0, 10.0, 300.0, 5.0]",
    "mpc.actuation_time_constant=0.0",
    "mpc.recovery=false",
    "mpc.angle_error=tangent",
]
Q_SCALES = (0.5, 1.0, 2.0, 4.0)
HORIZONS = (10, 20)
CHANGE_PENALTIES = (0.0, 5.0)
# The calibration errors of --calibration: the extractor's focal length
# scaled (faults.calibration.focal_scale, as the fault matrix's focal_error).
CALIBRATION = {
    "focal -10 %": ["faults.calibration.focal_scale=[0.9, 0.9]"],
    "focal +10 %": ["faults.calibration.focal_scale=[1.1, 1.1]"],
}
METRICS = (
    "centroid_u",
    "centroid_v",
    "area",
    "angle",
    "altitude_error",
    "along_shore_speed",
    "hovers",
)


def candidates():
    """``(name, overrides)`` of the grid, then the authors' weights."""
    for q, n, rd in itertools.product(Q_SCALES, HORIZONS, CHANGE_PENALTIES):
        Q = (BASE_Q * q).tolist()
        P = (BASE_Q * q / 10.0).tolist()
        overrides = BASE + [f"mpc.Q={Q}", f"mpc.P={P}", f"mpc.horizon={n}"]
        if rd > 0:
            overrides.append(f"mpc.R_delta={[rd] * 4}")
        yield f"q{q:g}_n{n}_rd{rd:g}", overrides
    yield "authors", list(AUTHORS)


def score(row, forward_speed):
    """The study's score of a candidate's mean metrics (lower is better)."""
    shortfall = max(0.0, 0.9 - row["along_shore_speed"] / forward_speed)
    return (
        row["centroid_u"] / 10.0
        + row["area"] / 0.05
        + row["angle"] / 2.0
        + row["altitude_error"] / 0.5
        + row["hovers"] / 20.0
        + 10.0 * shortfall
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    parser.add_argument(
        "--seeds", type=int, nargs="+", default=[0, 1, 2], help="seeds per candidate"
    )
    parser.add_argument(
        "--duration", type=float, default=20.0, help="simulated time a run [s]"
    )
    parser.add_argument(
        "--calibration",
        action="store_true",
        help="also fly each candidate with the focal length 10 %% short and "
        "long, and rank by the mean of the three conditions' scores",
    )
    add_study_arguments(parser, "output/tuning", "the study folder")
    args = parser.parse_args(argv)
    import pandas as pd

    from diagrams.scenarios import CoastlineTrackingScenario

    forward_speed = CoastlineTrackingScenario().forward_speed
    grid = list(candidates())
    conditions = {"nominal": []} | (CALIBRATION if args.calibration else {})
    sessions = {
        (name, condition, seed): Session(
            overrides=overrides + extra, seed=seed, duration=args.duration
        )
        for name, overrides in grid
        for condition, extra in conditions.items()
        for seed in args.seeds
    }
    rows = RunStudyRows(sessions.values(), args, "tuning")

    def condition_entry(name, condition):
        ids = [
            PrepareSession(sessions[(name, condition, s)]).session_id
            for s in args.seeds
        ]
        mine = rows.loc[[i for i in ids if i in rows.index]]
        mine = mine[mine["status"] == "ok"]
        entry = {"runs": len(mine)} | {m: float(mine[m].mean()) for m in METRICS}
        return entry | {"score": score(entry, forward_speed)}

    table = []
    for name, overrides in grid:
        entry = {"candidate": name} | condition_entry(name, "nominal")
        if args.calibration:
            scores = [entry["score"]]
            for condition in CALIBRATION:
                other = condition_entry(name, condition)
                entry[f"score, {condition}"] = other["score"]
                entry[f"u, {condition}"] = other["centroid_u"]
                scores.append(other["score"])
            entry["nominal score"] = entry["score"]
            entry["score"] = float(np.mean(scores))
        entry["overrides"] = " ".join(overrides)
        table.append(entry)
    frame = pd.DataFrame(table).sort_values("score")
    frame.to_csv(args.output_dir / "tuning.csv", index=False)
    # With --calibration: each condition's score and u after the nominal
    # errors; the ranking's score is their mean.
    extra = [
        f"{kind}, {condition}" for condition in CALIBRATION for kind in ("score", "u")
    ]
    extra = extra if args.calibration else []
    ranked_by = "the mean of the three conditions' scores" if extra else "score"
    lines = [
        f"# Coastline tuning study: {len(args.seeds)} seeds x "
        f"{args.duration:g} s, ranked by {ranked_by} (lower is better)",
        "",
        "| candidate | score | u [px] | v [px] | area | angle [deg] | "
        "altitude [m] | speed [m/s] | hovers |"
        + "".join(f" {name} |" for name in extra),
        "|---|---|---|---|---|---|---|---|---|" + "---|" * len(extra),
    ]
    for _, r in frame.iterrows():
        lines.append(
            f"| {r['candidate']} | {r['score']:.2f} | {r['centroid_u']:.2f} | "
            f"{r['centroid_v']:.2f} | {r['area']:.3f} | {r['angle']:.2f} | "
            f"{r['altitude_error']:.3f} | {r['along_shore_speed']:.2f} | "
            f"{r['hovers']:.1f} |" + "".join(f" {r[name]:.2f} |" for name in extra)
        )
    best = frame.iloc[0]
    lines += ["", f"Best: `{best['candidate']}`: `{best['overrides']}`"]
    (args.output_dir / "tuning.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    axes[0].barh(frame["candidate"], frame["score"], color="tab:blue")
    axes[0].invert_yaxis()
    axes[0].set_xlabel("score (lower is better)")
    axes[0].set_title("candidates, best first")
    axes[1].scatter(frame["centroid_u"], frame["angle"], c=frame["score"])
    for _, r in frame.iterrows():
        axes[1].annotate(r["candidate"], (r["centroid_u"], r["angle"]), fontsize=7)
    axes[1].set_xlabel("centroid error along u [px]")
    axes[1].set_ylabel("angle error [deg]")
    axes[1].set_title("the two errors the weights trade")
    fig.tight_layout()
    fig.savefig(args.output_dir / "tuning.png", dpi=110)
    plt.close(fig)
    print(f"wrote {args.output_dir / 'tuning.md'}, tuning.csv, tuning.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
