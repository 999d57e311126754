"""The paper's claims about its comparison, checked against a study's rows.

Each claim of the paper's section "Realistic Simulation Results" becomes a
:class:`Claim`: the paper's words, the number measured here, and a verdict
computed from that number by the rule stated in :attr:`Claim.rule`
(``reproduced``, ``partly`` or ``refuted``; ``not measured`` without
sessions). :func:`ClaimsMarkdown` writes them as a table.
"""

import dataclasses

import numpy as np
import pandas as pd

from studies.sessions import ERROR_METRICS

__all__ = [
    "VERDICTS",
    "SIGN_CONSISTENCY",
    "REFRESH_RATIO",
    "MEMORY_REDUCTION",
    "Claim",
    "SteadyStateErrorClaim",
    "SuperiorityClaims",
    "RefreshRateClaim",
    "MemoryClaims",
    "ClaimsMarkdown",
]

VERDICTS = ("reproduced", "partly", "refuted", "not measured")

# A steady-state error is "consistent" when its sign is the same in at
# least this fraction of the sessions [-].
SIGN_CONSISTENCY = 0.8
# "About three times": a ratio in this range reproduces the claim [-].
REFRESH_RATIO = (2.0, 4.0)
# "15-25 %" less memory [-].
MEMORY_REDUCTION = (0.15, 0.25)

_VS, _MOMENTS = "vs_nmpc", "moments_nmpc"
_METRIC_WORDS = {
    "centroid_u": "centroid along u",
    "centroid_v": "centroid along v",
    "area": "normalised area",
    "angle": "angle",
}


@dataclasses.dataclass
class Claim:
    """One claim of the paper and what was measured here."""

    claim: str  # the paper's words
    measured: str  # the numbers, with units and session counts
    verdict: str  # one of VERDICTS
    rule: str  # how the verdict follows from the numbers
    figure: str  # the figure that shows it


def _ok(rows, controller, column):
    """The finite values of a column over a controller's finished sessions,
    indexed by seed."""
    if column not in rows or rows.empty:
        return pd.Series(dtype=float)
    mine = rows[(rows["status"] == "ok") & (rows["controller"] == controller)]
    series = mine.set_index("seed")[column].astype(float)
    return series[np.isfinite(series)]


def _count_verdict(hits: int, total: int) -> str:
    if total == 0:
        return "not measured"
    if hits == total:
        return "reproduced"
    return "partly" if hits else "refuted"


def _band_verdict(value: float, band: tuple[float, float], floor: float) -> str:
    """ "reproduced" inside ``band``, "partly" above ``floor`` outside it,
    "refuted" at or below ``floor``."""
    low, high = band
    if low <= value <= high:
        return "reproduced"
    return "partly" if value > floor else "refuted"


def _medians(vs, moments, written) -> str:
    """The two controllers' medians, each ``written`` as text, with their
    session counts: "median A (VS-NMPC, n sessions) against B (...)"."""
    return (
        f"median {written(np.median(vs))} (VS-NMPC, {vs.size} sessions) "
        f"against {written(np.median(moments))} (image-moment NMPC, "
        f"{moments.size} sessions)"
    )


def SteadyStateErrorClaim(rows: pd.DataFrame, figure: str) -> Claim:
    """ "A consistent steady-state error with the control law from
    [Burlacu et al.]": per metric, the image-moment NMPC's mean signed
    error over each run's second half (its offset) has one sign in at
    least :data:`SIGN_CONSISTENCY` of the sessions and a median size above
    the VS-NMPC's."""
    parts, hits, total = [], 0, 0
    for metric, unit in ERROR_METRICS.items():
        moments = _ok(rows, _MOMENTS, f"{metric}_bias")
        vs = _ok(rows, _VS, f"{metric}_bias")
        if moments.empty or vs.empty:
            continue
        total += 1
        positive = float(np.mean(moments > 0))
        same_sign = max(positive, 1.0 - positive)
        size, vs_size = float(np.median(moments.abs())), float(np.median(vs.abs()))
        hit = same_sign >= SIGN_CONSISTENCY and size > vs_size
        hits += hit
        parts.append(
            f"{_METRIC_WORDS[metric]}: offset {float(np.median(moments)):+.3g} {unit} "
            f"(one sign in {100 * same_sign:.0f} % of {moments.size}), "
            f"median |offset| {size:.3g} against the VS-NMPC's {vs_size:.3g}"
        )
    return Claim(
        claim='The image-moment NMPC shows "a consistent steady-state error".',
        measured="; ".join(parts) or "no sessions",
        verdict=_count_verdict(hits, total),
        rule=(
            f"per metric: the offset keeps one sign in >= "
            f"{100 * SIGN_CONSISTENCY:.0f} % of the sessions and its median "
            f"size exceeds the VS-NMPC's; reproduced if on all four metrics, "
            f"refuted if on none"
        ),
        figure=figure,
    )


def SuperiorityClaims(rows: pd.DataFrame, figure: str) -> list[Claim]:
    """ "Superiority" on each metric: "the lower mean and standard
    deviation" of the VS-NMPC's mean |error| over the sessions."""
    claims = []
    rule = (
        "reproduced if both the mean and the standard deviation are lower, "
        "partly if one is, refuted if neither"
    )
    for metric, unit in ERROR_METRICS.items():
        vs, moments = _ok(rows, _VS, metric), _ok(rows, _MOMENTS, metric)
        words = _METRIC_WORDS[metric]
        claim = (
            f"The VS-NMPC is superior on the {words} error "
            f'("lower mean and standard deviation").'
        )
        if vs.empty or moments.empty:
            claims.append(Claim(claim, "no sessions", "not measured", rule, figure))
            continue
        lower_mean = vs.mean() < moments.mean()
        lower_std = vs.std(ddof=0) < moments.std(ddof=0)
        verdict = _count_verdict(int(lower_mean) + int(lower_std), 2)
        measured = (
            f"VS-NMPC {vs.mean():.3g} +- {vs.std(ddof=0):.3g} {unit} "
            f"({vs.size} sessions), image-moment NMPC {moments.mean():.3g} "
            f"+- {moments.std(ddof=0):.3g} {unit} ({moments.size} sessions)"
        )
        claims.append(Claim(claim, measured, verdict, rule, figure))
    return claims


def RefreshRateClaim(rows: pd.DataFrame, figure: str) -> Claim:
    """ "Approximately three times higher refresh rates": the ratio of the
    median refresh rates (solves per second of the controller's own
    compute) over the sessions."""
    vs, moments = _ok(rows, _VS, "refresh_rate"), _ok(rows, _MOMENTS, "refresh_rate")
    claim = 'The VS-NMPC runs at "approximately three times higher refresh rates".'
    low, high = REFRESH_RATIO
    rule = (
        f"reproduced if the ratio of median refresh rates is in [{low:g}, "
        f"{high:g}], partly if above 1 outside it, refuted if at most 1"
    )
    if vs.empty or moments.empty:
        return Claim(claim, "no sessions", "not measured", rule, figure)
    ratio = float(np.median(vs) / np.median(moments))
    verdict = _band_verdict(ratio, REFRESH_RATIO, 1.0)
    solves = _medians(vs, moments, lambda rate: f"{rate:.0f} solves/s")
    measured = f"{solves}: ratio {ratio:.2f}"
    return Claim(claim, measured, verdict, rule, figure)


def MemoryClaims(
    rows: pd.DataFrame, figure: str, fresh: pd.DataFrame | None = None
) -> list[Claim]:
    """ "A reduction in memory consumption around 15-25 %": one minus the
    ratio of the medians, for the controller's peak allocation during a
    solve (the study's ``rows``) and for the peak resident set of a fresh
    process that runs one session (``fresh``, studies.memory's rows: a
    study worker's resident set depends on the sessions it ran before)."""
    claims = []
    low, high = MEMORY_REDUCTION
    rule = (
        f"reproduced if 1 - median(VS-NMPC) / median(image-moment NMPC) is "
        f"in [{100 * low:.0f} %, {100 * high:.0f} %], partly if positive "
        f"outside it, refuted if not positive"
    )
    empty = pd.DataFrame()
    for table, column, words in (
        (
            rows,
            "controller_peak_memory",
            "the controller's peak allocation in a solve (the median over the "
            "traced solves)",
        ),
        (
            empty if fresh is None else fresh,
            "process_peak_rss",
            "the peak resident set (RSS) of a fresh process running one session",
        ),
    ):
        claim = f'The VS-NMPC uses "15-25 %" less memory: {words}.'
        vs, moments = _ok(table, _VS, column), _ok(table, _MOMENTS, column)
        if vs.empty or moments.empty:
            claims.append(Claim(claim, "no sessions", "not measured", rule, figure))
            continue
        reduction = 1.0 - float(np.median(vs) / np.median(moments))
        verdict = _band_verdict(reduction, MEMORY_REDUCTION, 0.0)
        measured = (
            f"{_medians(vs, moments, _bytes)}: {100 * abs(reduction):.1f} % "
            f"{'less' if reduction >= 0 else 'more'}"
        )
        claims.append(Claim(claim, measured, verdict, rule, figure))
    return claims


def _bytes(value: float) -> str:
    if value < 1024**2:
        return f"{value / 1024:.1f} KiB"
    return f"{value / 1024**2:.1f} MiB"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def ClaimsMarkdown(claims: list[Claim], preamble: str = "") -> str:
    """The claims as a Markdown table (claim, measured, verdict, rule,
    figure), after an optional preamble."""
    lines = [preamble.rstrip(), ""] if preamble else []
    lines += [
        "| claim | measured here | verdict | rule | figure |",
        "|---|---|---|---|---|",
    ]
    for c in claims:
        cells = (c.claim, c.measured, f"**{c.verdict}**", c.rule, c.figure)
        lines.append("| " + " | ".join(_cell(x) for x in cells) + " |")
    return "\n".join(lines) + "\n"
