"""The verification report: every check of the paper's claims, typed.

:func:`run_verification` runs the studies of this package on one
:class:`~analysis.config.VerificationConfig` and returns a
:class:`VerificationReport` of their findings; :func:`build_report`
renders it as Markdown (:mod:`analysis.markdown`) and returns the text
with the headline figures (what the tests pin). The studies, in order:

1. symbolic derivation of g (:mod:`analysis.symbolic_g`);
2. Lipschitz constants, Lemmas 2 to 4 (:mod:`analysis.lipschitz`,
   :mod:`analysis.stage_cost_bounds`);
3. NMPC closed loops (:mod:`analysis.closed_loop`), prediction error
   (Lemma 1) and the feasibility bound on the disturbance
   (:mod:`analysis.disturbance`, with :mod:`analysis.terminal_set`);
4. stability: plant + PID at hover (:mod:`analysis.hover`), J* along the
   NMPC loops (Lemma 5) and Assumption 2 (:mod:`analysis.stability`).
"""

from __future__ import annotations

import dataclasses
import time

from analysis.closed_loop import run_closed_loops
from analysis.config import VerificationConfig
from analysis.disturbance import (
    FeasibilityCheck,
    Lemma1Finding,
    run_prediction_error_study,
)
from analysis.hover import HoverFinding, run_hover_study
from analysis.lipschitz import Lemma2Finding, run_lemma2_study
from analysis.markdown import SECTION_TITLES, render_markdown
from analysis.stability import (
    Assumption2Finding,
    IssCheck,
    run_assumption_2_study,
    run_iss_study,
)
from analysis.stage_cost_bounds import (
    Lemma3Finding,
    Lemma4Finding,
    run_stage_cost_study,
)
from analysis.symbolic_g import GDerivationFinding, run_g_derivation_study
from analysis.terminal_set import TerminalSet, terminal_set

__all__ = [
    "SECTION_TITLES",
    "ReportOptions",
    "VerificationReport",
    "run_verification",
    "build_report",
]


@dataclasses.dataclass
class ReportOptions:
    """How much work the report does (the defaults are the full study)."""

    vertex_counts: tuple[int, ...] = (3, 4, 5, 6, 7, 8)  # N of the derivation
    lipschitz_samples: int = 100_000  # random samples per box (>= 1e5)
    lipschitz_leaves: int = 4096  # sub-boxes of the certified bound, Lemma 2
    stage_cost_leaves: int = 4096  # sub-boxes, Lemma 3
    closed_loop_runs: int = 3  # seeded NMPC runs
    closed_loop_steps: int = 80  # control periods per run
    nmpc_solver: str = "ipopt"  # "ipopt" (reference) or "rti"
    nmpc_max_solve_time: float = 2.0  # IPOPT's wall-time cap here [s]
    assumption2_samples: int = 2000  # polygons in the terminal set
    ibvs_gains: tuple[float, ...] = (0.5, 1.0, 2.0)  # lambda of h [1/s]
    seed: int = 0  # every random draw derives from it

    @staticmethod
    def quick() -> ReportOptions:
        """A small configuration: seconds, not minutes (for tests)."""
        return ReportOptions(
            vertex_counts=(3, 4, 5),
            lipschitz_samples=20_000,
            lipschitz_leaves=64,
            stage_cost_leaves=256,
            closed_loop_runs=1,
            closed_loop_steps=20,
            nmpc_solver="rti",
            assumption2_samples=200,
            ibvs_gains=(1.0,),
        )


@dataclasses.dataclass
class VerificationReport:
    """Every finding of the report, and what it was run on."""

    config: VerificationConfig
    options: ReportOptions
    g_derivation: GDerivationFinding
    lemma2: Lemma2Finding
    lemma3: Lemma3Finding
    lemma4: Lemma4Finding
    terminal_set: TerminalSet  # E_N, E_f of the feasibility bound and Lemma 5
    lemma1: Lemma1Finding
    feasibility: FeasibilityCheck
    hover: HoverFinding
    iss: IssCheck
    assumption2: Assumption2Finding
    timings: dict[str, float]  # wall time per group of studies [s]

    def headline_figures(self) -> dict:
        """The headline figures by name (what :func:`build_report` returns)."""
        return {
            "g_closed_form_exact": self.g_derivation.closed_form_exact,
            "g_paper_disagreeing_entries": self.g_derivation.paper_disagreeing_entries,
            "g_row3_ratio_relative_error": self.g_derivation.row3_ratio_relative_error,
            "L_f_verdicts": [(r.box.name, r.bounds) for r in self.lemma2.rows],
            "L_f_brackets": self.lemma2.brackets,
            "L_f_paper": self.lemma2.paper_L_f,
            "L_f_lower_nominal": self.lemma2.nominal_lower,
            "L_F_verdicts": [(b.name, b) for b in self.lemma3.rows],
            "L_F_plateau": (
                self.lemma3.plateau.paper,
                self.lemma3.plateau.lower,
                self.lemma3.plateau.upper,
            ),
            "L_F_brackets": self.lemma3.brackets,
            "lemma4_paper_margin": self.lemma4.paper_margin,
            "lemma4_error_margin": self.lemma4.error_margin,
            "lemma1_holds_paper": self.lemma1.paper.holds,
            "lemma1_ratio_at_n": self.lemma1.ratio_at_n,
            "feasibility": self.feasibility,
            "hover_stable": self.hover.nominal.stable,
            "hover": self.hover.nominal,
            "iss": self.iss,
            "P_below_Q": self.assumption2.P_below_Q,
            "assumption2": [(r.sampled, r.sos) for r in self.assumption2.rows],
        }


def run_verification(
    config: VerificationConfig | None = None, options: ReportOptions | None = None
) -> VerificationReport:
    """Runs every study and collects the findings.

    Args:
        config: the NMPC configuration, scene and vehicle (default: the
            NMPC's defaults).
        options: sizes of the studies (default: the full study).
    """
    config = VerificationConfig() if config is None else config
    options = ReportOptions() if options is None else options
    timings = {}
    start = time.perf_counter()

    def lap(name):
        timings[name] = time.perf_counter() - start - sum(timings.values())

    g_derivation = run_g_derivation_study(options.vertex_counts, options.seed)
    lap("symbolic")
    lemma2 = run_lemma2_study(
        config, options.lipschitz_samples, options.seed, options.lipschitz_leaves
    )
    lemma3, lemma4 = run_stage_cost_study(
        config, options.lipschitz_samples, options.seed, options.stage_cost_leaves
    )
    lap("lipschitz")
    records = run_closed_loops(
        config,
        options.closed_loop_runs,
        options.closed_loop_steps,
        options.nmpc_solver,
        options.nmpc_max_solve_time,
        options.seed,
    )
    terminal = terminal_set(config)
    lemma1, feasibility = run_prediction_error_study(config, records, lemma2, terminal)
    lap("closed loops")
    hover = run_hover_study(config)
    iss = run_iss_study(config, records, lemma2, lemma3, terminal)
    assumption2 = run_assumption_2_study(
        config, options.ibvs_gains, options.assumption2_samples, options.seed
    )
    lap("stability")
    return VerificationReport(
        config,
        options,
        g_derivation,
        lemma2,
        lemma3,
        lemma4,
        terminal,
        lemma1,
        feasibility,
        hover,
        iss,
        assumption2,
        timings,
    )


def build_report(
    config: VerificationConfig | None = None, options: ReportOptions | None = None
) -> tuple[str, dict]:
    """Runs every check and returns ``(markdown, headline figures)``.

    Args:
        config: the NMPC configuration, scene and vehicle (default: the
            NMPC's defaults).
        options: sizes of the studies (default: the full study).
    """
    report = run_verification(config, options)
    return render_markdown(report), report.headline_figures()
