"""Sections 3 and 4 of the verification report: the prediction error
(Lemma 1) with the feasibility bound, and stability (the hover
linearisation, Lemma 5, the terminal set, Assumption 2).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from analysis.hover import POSITION_AND_YAW
from analysis.markdown_blocks import (
    SECTION_TITLES,
    blocks,
    number,
    paragraph,
    table,
    yes_no,
)

if TYPE_CHECKING:
    from analysis.report import VerificationReport

__all__ = [
    "section_disturbance",
    "section_stability",
]


# ------------------------------------------------------------ section 3


def section_disturbance(report: VerificationReport) -> str:
    lemma1, feasibility, terminal = (
        report.lemma1,
        report.feasibility,
        report.terminal_set,
    )
    checks = (lemma1.paper, lemma1.sampled, lemma1.unit)
    n = report.config.horizon
    rows = [
        [i, number(lemma1.paper.worst_error[i]), *(number(c.bound[i]) for c in checks)]
        for i in range(1, n + 1)
    ]
    spec = lemma1.disturbance
    return blocks(
        SECTION_TITLES[2],
        paragraph(
            f"{lemma1.runs} closed loop(s) of {lemma1.steps} steps, NMPC solver "
            f"`{lemma1.solver}`, {100 * lemma1.success_fraction:.0f} % "
            f"successful solves. True image dynamics: the interaction model with "
            f"10 Euler sub-steps a period plus a target motion the NMPC is not "
            f"told of: drift {spec.drift} /s and uniform noise +-{spec.noise} /s "
            f"per vertex (|w|_inf <= {spec.bound()} /s). xi_k is measured as "
            f"the gap between the true x~_(k+1) and the nominal prediction."
        ),
        "### Lemma 1",
        paragraph(
            f"Each plan replayed open loop on the true system; xi = "
            f"{number(lemma1.paper.xi)} (largest |xi| met along the replays)."
        ),
        table(
            [
                "i",
                "largest e(k+i|k)",
                f"bound, L_f = {number(lemma1.paper.L_f)} (paper)",
                f"bound, L_f = {number(lemma1.sampled.L_f)} (sampled, nominal box)",
                "bound, L_f = 1",
            ],
            rows,
        ),
        paragraph(
            f"Lemma 1 {yes_no(lemma1.paper.holds, 'holds', 'FAILS')} with the "
            f"paper's L_f; at i = n the measured error is {number(lemma1.ratio_at_n)} "
            f"of the bound (i = 1 is tight by definition of xi). The bound with "
            f"L_f = 1 (i xi) {yes_no(lemma1.unit.holds, 'also holds', 'fails')}: "
            f"the errors grow slower than linearly here, so the geometric growth "
            f"in the lemma is very conservative."
        ),
        "### Feasibility bound on xi (eq. feasibility_condition)",
        paragraph(
            f"eps_0 = {number(terminal.eps0)} (half the radius on which the IBVS law "
            f"of section 4 with lambda = {number(terminal.gain)} /s stays within the "
            f"input limits), a_eps = max(P) eps_0^2 = {number(terminal.a_eps)}, "
            f"a_eps_f = a_eps/2, L_E = 2 eps_0 sigma_max(P)."
        ),
        table(
            [
                "xi_max (paper L_f)",
                "xi_max (sampled L_f)",
                "xi measured",
                "satisfied",
                "terminal x^(k+n|k) in E_f",
            ],
            [
                [
                    number(feasibility.xi_max_paper),
                    number(feasibility.xi_max_lower),
                    number(feasibility.xi_measured),
                    yes_no(feasibility.satisfied_paper),
                    f"{100 * feasibility.terminal_fraction:.0f} %",
                ]
            ],
        ),
        paragraph(
            "A larger L_f gives a smaller xi_max, and the true L_f is at least "
            "the sampled lower bound, so the true admissible xi is at most the "
            "second figure: the runs violate the condition whatever the true "
            f"constant. The bound shrinks like L_f^-(n-1): with n = {n} it "
            "admits almost no disturbance, far below what the loops met (and met "
            "without losing the target), so the condition is sufficient at best "
            "and says little about this controller."
        ),
    )


# ------------------------------------------------------------ section 4


def _eigenvalue(lam: complex) -> str:
    sign = "+" if lam.imag >= 0 else "-"
    return f"{lam.real:.4g} {sign} {abs(lam.imag):.3g}j"


def _sos_verdict(feasible: bool) -> str:
    return "feasible" if feasible else "infeasible"


def section_stability(report: VerificationReport) -> str:
    hover, iss, terminal = report.hover, report.iss, report.terminal_set
    nominal, vehicle = hover.nominal, hover.vehicle
    order = np.argsort(nominal.reduced_eigenvalues.real)
    eigenvalue_rows = [
        [_eigenvalue(lam), number(abs(lam)), number(zeta, 3)]
        for lam, zeta in zip(
            nominal.reduced_eigenvalues[order], nominal.damping[order], strict=True
        )
    ]
    robust_rows = [
        [
            f"x {row.scale}",
            yes_no(row.linearization.stable),
            number(row.linearization.reduced_eigenvalues.real.max()),
            number(row.linearization.damping.min(), 3),
        ]
        for row in hover.mass_scaled
    ]
    entries = [f"{name} = {value}" for name, value in hover.nonzero_entries()]
    sampled_rows, sos_rows = [], []
    for row in report.assumption2.rows:
        a2, sos = row.sampled, row.sos
        scaled = (
            [_sos_verdict(f) for f in row.scaled_P_feasible]
            if row.scaled_P_feasible is not None
            else ["-", "-"]
        )
        sampled_rows.append(
            [
                number(row.gain),
                number(row.eps0),
                a2.samples,
                f"{100 * a2.fraction_holding:.0f} %",
                number(a2.worst_margin),
                number(a2.P_scale_needed),
            ]
        )
        sos_rows.append(
            [
                number(row.gain),
                sos.solver,
                _sos_verdict(sos.feasible),
                number(sos.min_eig),
                number(sos.P_scale_needed),
                *scaled,
            ]
        )
    p_below_q = report.assumption2.P_below_Q
    return blocks(
        SECTION_TITLES[3],
        "### Plant + cascaded PID at hover (Drake `Linearize`)",
        paragraph(
            f"The configured vehicle (mass {vehicle.mass} kg, principal inertias "
            f"{vehicle.inertia_xx}, {vehicle.inertia_yy}, {vehicle.inertia_zz} "
            f"kg m^2) and its PID, zero velocity command, equilibrium residual "
            f"|xdot| = {nominal.residual:.1e}. The {len(POSITION_AND_YAW)} states "
            f"x, y, z, yaw are pure integrators under velocity control "
            f"(eigenvalues 0, as expected); the other "
            f"{nominal.reduced_eigenvalues.size}:"
        ),
        table(["eigenvalue", "|lambda| [1/s]", "damping ratio"], eigenvalue_rows),
        paragraph(
            f"{yes_no(nominal.stable, 'Stable', 'NOT stable')}: all of them in the "
            f"open left half plane; slowest "
            f"{number(-nominal.reduced_eigenvalues.real.max())} /s, least damping "
            f"{number(nominal.damping.min(), 3)}."
        ),
        "Mass and inertia of the flown vehicle off the PID's model:",
        table(["m, I scale", "stable", "max Re", "least damping"], robust_rows),
        paragraph(
            "The plant's linear model at hover with mass m and principal "
            "inertias Ixx, Iyy, Izz as symbols (`ToSymbolic`, symbolic numeric "
            "parameters, symbolic Jacobian; state order x, y, z, roll, pitch, "
            "yaw, then rates; nonzero entries):"
        ),
        "    " + "\n    ".join(entries),
        "### J* as an ISS Lyapunov function (Lemma 5, m = 0)",
        paragraph(
            f"{iss.steps} consecutive successful solves: J* decreased on "
            f"{100 * iss.fraction_decreasing:.0f} % of the steps; largest "
            f"increase {number(iss.largest_increase)}. Lemma 5's bound "
            f"L_z0 e(k|k-1) - F_lower(x~_(k-1)) with L_z0 = "
            f"{number(iss.L_z0)} (paper's L_f and L_F, L_E = "
            f"{number(terminal.L_E)}) was "
            f"exceeded {iss.violations} times; the largest Delta J* / "
            f"bound where the bound is positive is "
            f"{number(iss.largest_bound_use)}: the bound is valid here but "
            f"vacuous (L_f^(n-1) makes it huge)."
        ),
        "### Assumption 2 with the IBVS law h = -lambda g_free^+ e, E = e'Pe",
        paragraph(
            "Sampled on the model (Euler step, exact g, full F with both "
            "barriers), polygons near the desired one with |e| <= eps_0 (eps_0: "
            "half the radius keeping h within the input limits):"
        ),
        table(
            [
                "lambda [1/s]",
                "eps_0",
                "samples",
                "E(f)-E <= -F holds",
                "worst margin",
                "P scale needed",
            ],
            sampled_rows,
        ),
        paragraph(
            "Sum of squares on the polynomial surrogate (g frozen at the desired "
            "polygon, B_x = 0 on the plateau, B_nu replaced by its quadratic "
            "upper bound on the ball). The surrogate's condition is a "
            "homogeneous quadratic form in e, so the SOS program is an LMI; k is "
            "the exact smallest scale of P for which it passes:"
        ),
        table(
            [
                "lambda",
                "solver",
                "configured P",
                "min eig of the form",
                "k",
                "P x 0.99 k",
                "P x 1.01 k",
            ],
            sos_rows,
        ),
        paragraph(
            f"Whenever P <= Q (here: {'yes' if p_below_q else 'no'}), Assumption "
            "2 cannot hold for any local controller: E(f) >= 0 gives E(f) - E >= "
            "-e'Pe >= -e'Qe, while F >= e'Qe + nu'R nu, so E(f) - E + F >= "
            "nu'R nu >= 0, with equality only for nu = 0, which leaves e "
            "unchanged. For the IBVS h the samples need P scaled by the 'P scale "
            "needed' above, the surrogate by k (its worst direction is the "
            "component whose error is cheap in Q and P but whose correcting "
            "input is expensive in R: with the defaults, the log-area, "
            "q_3 = p_3 = 1 against r_vz = 300)."
        ),
    )
