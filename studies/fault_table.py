"""The fault matrix's results: its CSV columns and success limits, the
per-fault summary table and its figure (``examples/fault_matrix.py``).
"""

import csv
import math
import pathlib

import numpy as np

__all__ = [
    "COLUMNS",
    "MIN_VALID_FRACTION",
    "MAX_MEAN_CENTROID_ERROR",
    "cell",
    "read_rows",
    "summarise",
    "plot",
    "print_table",
]

COLUMNS = (
    "fault", "level", "seed", "completed", "success", "fov_violations",
    "mean_u", "mean_v", "mean_area", "mean_angle", "hovers", "reacquire_time",
    "valid_fraction", "searches", "failed_solves", "termination", "wall_time",
    "scenario_hash", "error",
)  # fmt: skip

# The success rule (see the module docstring).
MIN_VALID_FRACTION = 0.95
MAX_MEAN_CENTROID_ERROR = 25.0  # [px]


def cell(value):
    """A row's value as its CSV cell: floats to 6 digits, NaN empty."""
    if isinstance(value, float):
        if math.isnan(value):
            return ""
        return "inf" if math.isinf(value) else f"{value:.6g}"
    return value


def read_rows(path: pathlib.Path) -> list[dict]:
    """The rows of a fault-matrix CSV (none if there is no file).

    Raises:
        ValueError: if its columns are not :data:`COLUMNS`.
    """
    if not path.is_file():
        return []
    with path.open(newline="") as file:
        reader = csv.DictReader(file)
        if tuple(reader.fieldnames or ()) != COLUMNS:
            raise ValueError(
                f"{str(path)!r} has columns {reader.fieldnames}, not {list(COLUMNS)}; "
                "move it away or pass --fresh"
            )
        return list(reader)


def _number(text):
    return float(text) if text not in ("", None) else math.nan


def summarise(rows: list[dict], order=()) -> list[dict]:
    """Per fault and level: runs, success rate and means over the seeds.

    Args:
        rows: the CSV's rows (strings).
        order: ``(fault, level)`` pairs in the order of the table; the
            other pairs of ``rows`` follow in their order.
    """
    groups = {key: [] for key in order}
    for row in rows:
        groups.setdefault((row["fault"], row["level"]), []).append(row)
    groups = {key: mine for key, mine in groups.items() if mine}
    table = []
    for (fault, level), mine in groups.items():
        entry = {"fault": fault, "level": level, "runs": len(mine)}
        entry["success"] = np.mean([r["success"] == "True" for r in mine])
        for name in (
            "mean_u", "mean_v", "mean_area", "mean_angle", "valid_fraction",
            "hovers", "searches", "failed_solves", "fov_violations",
            "reacquire_time",
        ):  # fmt: skip
            values = np.array([_number(r[name]) for r in mine])
            finite = values[~np.isnan(values)]
            entry[name] = float(np.mean(finite)) if finite.size else math.nan
        entry["errors"] = sum(bool(r["error"]) for r in mine)
        table.append(entry)
    return table


def _colour(success_rate: float) -> str:
    if success_rate == 1:
        return "tab:green"
    return "tab:orange" if success_rate > 0 else "tab:red"


def plot(table: list[dict], path: pathlib.Path):
    """Success rate, mean |u| and |v| and valid fraction per fault level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [f"{e['fault']} {e['level']}" for e in table]
    y = np.arange(len(table))
    panels = (
        ("success", "success rate [-]", None),
        ("mean_u", "last-third mean |u| [px]", MAX_MEAN_CENTROID_ERROR),
        ("mean_v", "last-third mean |v| [px]", MAX_MEAN_CENTROID_ERROR),
        ("valid_fraction", "valid fraction [-]", MIN_VALID_FRACTION),
    )
    fig, axes = plt.subplots(
        1, len(panels), figsize=(15, 1.5 + 0.26 * len(table)), sharey=True
    )
    for ax, (name, title, limit) in zip(axes, panels, strict=True):
        values = np.array([e[name] for e in table], dtype=float)
        ax.barh(y, np.nan_to_num(values), color=[_colour(e["success"]) for e in table])
        if limit is not None:
            ax.axvline(limit, color="black", lw=1, ls="--")
        ax.set_title(title)
        ax.grid(alpha=0.3, axis="x")
    axes[0].set_yticks(y, labels)
    axes[0].invert_yaxis()
    fig.suptitle(
        "coastline tracking under faults (mean over seeds; green: every seed a "
        "success, orange: some, red: none; dashed: the success limits)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def print_table(table):
    """Prints :func:`summarise`'s table as Markdown."""
    print(
        "| fault | level | runs | success | mean u [px] | mean v [px] | area | "
        "angle [deg] | valid | hovers | searches | failed solves | fov viol. | "
        "reacquire [s] | errors |"
    )
    print("|---" * 15 + "|")
    for e in table:
        print(
            f"| {e['fault']} | {e['level']} | {e['runs']} | {e['success']:.2f} | "
            f"{e['mean_u']:.1f} | {e['mean_v']:.1f} | {e['mean_area']:.3f} | "
            f"{e['mean_angle']:.2f} | {e['valid_fraction']:.3f} | "
            f"{e['hovers']:.1f} | {e['searches']:.1f} | {e['failed_solves']:.1f} | "
            f"{e['fov_violations']:.1f} | {e['reacquire_time']:.2f} | "
            f"{e['errors']} |"
        )
