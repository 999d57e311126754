"""Statistics of a study's rows and the paper's bar figures.

:func:`Summarise` groups the rows of the sessions that ran (status
``ok``) and gives, per group and metric, the mean, standard deviation
(population), minimum, median, maximum and count. :func:`SaveBarFigure`
draws the paper's statistics figures from it: one panel per metric, one
bar per group at the mean (or median), the standard deviation as an error
bar clipped at zero, and the minimum-maximum range as a whisker of its own
colour beside it.
"""

import math
import pathlib

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

__all__ = ["STATISTICS", "Summarise", "SaveBarFigure", "GROUP_COLOURS"]

STATISTICS = ("mean", "std", "min", "median", "max", "count")

# Bar colours in group order: black and blue as the paper's figures, then
# grey.
GROUP_COLOURS = (
    "black",
    "tab:blue",
    "tab:gray",
    "tab:green",
    "tab:purple",
    "tab:brown",
)
_STD_COLOUR = "tab:red"
_RANGE_COLOUR = "tab:orange"


def Summarise(rows: pd.DataFrame, by: str, metrics) -> pd.DataFrame:
    """Per-group statistics of the finished sessions' metrics.

    Args:
        rows: a study's rows (``ResultTable.Read``).
        by: the column to group by (``controller``, ``target_preset``).
        metrics: the metric columns.

    Returns:
        A frame indexed by group, with columns ``(metric, statistic)`` for
        the statistics of :data:`STATISTICS`; NaN values (a metric that
        does not apply) are left out of each statistic.
    """
    ok = rows[rows["status"] == "ok"]
    columns = pd.MultiIndex.from_product([list(metrics), STATISTICS])
    table = pd.DataFrame(
        index=pd.Index(sorted(ok[by].unique()), name=by), columns=columns, dtype=float
    )
    for group, members in ok.groupby(by):
        for metric in metrics:
            values = members[metric].astype(float).to_numpy()
            values = values[np.isfinite(values)]
            if not values.size:
                table.loc[group, (metric, "count")] = 0
                continue
            table.loc[group, metric] = [
                values.mean(),
                values.std(),
                values.min(),
                float(np.median(values)),
                values.max(),
                values.size,
            ]
    return table


def SaveBarFigure(
    summary: pd.DataFrame,
    metrics: dict[str, str],
    path: str | pathlib.Path,
    title: str,
    *,
    centre: str = "mean",
    group_labels: dict[str, str] | None = None,
    columns: int = 4,
) -> pathlib.Path:
    """The paper's statistics figure, one panel per metric.

    Args:
        summary: :func:`Summarise`'s frame.
        metrics: ``{metric: axis label in words with its unit}``.
        path: the PNG to write.
        title: the figure's title.
        centre: what the bars show, ``"mean"`` or ``"median"``.
        group_labels: ``{group: label}`` for the bars (default the group).
        columns: panels per row.

    Returns:
        ``path``.
    """
    groups = list(summary.index)
    labels = [(group_labels or {}).get(g, str(g)) for g in groups]
    rows = math.ceil(len(metrics) / columns)
    width = min(columns, len(metrics))
    fig, axes = plt.subplots(
        rows, width, figsize=(3.6 * width + 0.4, 3.9 * rows), squeeze=False
    )
    x = np.arange(len(groups))
    for ax, (metric, label) in zip(axes.flat, metrics.items(), strict=False):
        stats = summary[metric]
        height = stats[centre].to_numpy(float)
        std = stats["std"].to_numpy(float)
        colours = [GROUP_COLOURS[i % len(GROUP_COLOURS)] for i in range(len(groups))]
        ax.bar(x, height, width=0.6, color=colours, alpha=0.85)
        # The standard deviation, clipped where it would dip below zero.
        lower = np.minimum(std, np.maximum(height, 0.0))
        ax.errorbar(
            x - 0.1,
            height,
            yerr=[lower, std],
            fmt="none",
            ecolor=_STD_COLOUR,
            elinewidth=2,
            capsize=5,
        )
        low, high = stats["min"].to_numpy(float), stats["max"].to_numpy(float)
        ax.errorbar(
            x + 0.1,
            height,
            yerr=[height - low, high - height],
            fmt="none",
            ecolor=_RANGE_COLOUR,
            elinewidth=2,
            capsize=5,
        )
        ax.set_xticks(x, labels, rotation=20, ha="right")
        ax.set_ylabel(label)
        ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3, axis="y")
    for ax in list(axes.flat)[len(metrics) :]:
        ax.axis("off")
    handles = [
        plt.Rectangle((0, 0), 1, 1, color="black", alpha=0.85),
        plt.Line2D([], [], color=_STD_COLOUR, lw=2),
        plt.Line2D([], [], color=_RANGE_COLOUR, lw=2),
    ]
    fig.legend(
        handles,
        [
            f"bar: {centre} over sessions",
            "standard deviation (clipped at zero)",
            "minimum to maximum",
        ],
        loc="lower center",
        ncol=3,
        frameon=False,
    )
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    path = pathlib.Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
