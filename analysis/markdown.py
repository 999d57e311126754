"""The verification report as Markdown: pure formatting of typed findings.

:func:`render_markdown` turns a :class:`~analysis.report.VerificationReport`
into the report's text; no study runs here. The report opens with the
configuration it checks and a :data:`GLOSSARY` of every symbol it uses,
then a summary and the sections :data:`SECTION_TITLES`. Prose is wrapped
at :data:`LINE_WIDTH` characters; an expression too long to read in place
is shortened, with the full text in a side file (:func:`side_files`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from analysis.markdown_blocks import (
    LINE_WIDTH,
    SECTION_TITLES,
    blocks,
    number,
    paragraph,
    yes_no,
)
from analysis.markdown_closed_loop import section_disturbance, section_stability
from analysis.markdown_derivation import (
    DERIVED_G34_FILE,
    section_lipschitz,
    section_symbolic,
)

if TYPE_CHECKING:
    from analysis.report import VerificationReport

__all__ = [
    "SECTION_TITLES",
    "GLOSSARY",
    "LINE_WIDTH",
    "DERIVED_G34_FILE",
    "render_markdown",
    "side_files",
]

# (symbol, what it is, in words, with its unit), in the order of first use.
GLOSSARY = (
    ("s", "the polygon's N vertices (x_j, y_j) in the image [normalized]"),
    ("N", "the number of vertices [-]"),
    ("x~", "the polygon state [xbar, ybar, log(A), tan(a)] [normalized, -, -]"),
    ("xbar, ybar", "the mean of the vertices [normalized]"),
    ("a", "the angle of the line through the reference vertices 1 and 2 [rad]"),
    ("x~_des", "the desired polygon state [as x~]"),
    ("e", "the state error x~ - x~_des [as x~]"),
    ("|.|", "the Euclidean norm; of x~ or e in mixed units [x~ units]"),
    ("A", "the signed (shoelace) area of the polygon [normalized^2]"),
    ("x_c, y_c", "the area centroid of the polygon [normalized]"),
    ("d_j", "the shoelace term x_j y_(j+1) - x_(j+1) y_j [normalized^2]"),
    ("E1", "x_1 + x_2 - 2 xbar, the denominator of tan(a) [normalized]"),
    ("Z, z", "the depth of the target plane [m]"),
    ("nu", "the camera twist [vx, vy, vz, wx, wy, wz] [m/s, rad/s]"),
    ("nu_max", "the NMPC's twist limits, |nu_p| < nu_max_p [m/s, rad/s]"),
    ("nu_z, w_z", "the limits of vz [m/s] and of wz [rad/s]"),
    ("g", "g(x~; s), the polygon dynamics dx~/dt = g nu [x~ units per twist unit]"),
    ("g_ij", "the entry of g in row i, column j (1-based) [as g]"),
    ("L(s, Z)", "the stacked point interaction matrix, ds/dt = L nu [as g]"),
    ("dt", "the prediction step of the NMPC [s]"),
    ("n", "the prediction horizon [steps]"),
    ("f", "the nominal discrete map [s, x~] -> one Euler step later [-]"),
    ("J", "the Jacobian of f in [s, x~] at a fixed twist [-]"),
    ("M", "a matrix of upper bounds of |J_ij| over a box (intervals) [-]"),
    ("L_f", "the Lipschitz constant of f on a set (Lemma 2) [-]"),
    ("Q, R, P", "the diagonal weights of e, nu and the terminal e [cost per unit^2]"),
    ("q_i, r_i, p_i", "the diagonal entries of Q, R and P (r_vz: of vz) [as Q, R, P]"),
    ("sigma_max(.), ||.||_2", "the largest singular value of a matrix [as the matrix]"),
    ("F", "the stage cost e'Qe + nu'R nu + B_x + B_nu [cost]"),
    ("B_x", "the recentred state barrier b_1 + b_2, zero at x~_des [cost]"),
    ("B_nu", "the input barrier, zero at nu = 0 [cost]"),
    ("b_1, b_2", "1/L1 and 1/L2, the field-of-view and area barriers [cost]"),
    ("L1, L2", "the field-of-view and area constraint functions, in [0, 1] [-]"),
    ("L'", "the derivative of a constraint function in rho [-]"),
    ("rho", "the distance to a constraint boundary in units of its margin [-]"),
    ("sigma_min", "the smallest admissible area, L2's lower bound [normalized^2]"),
    ("L_F", "the Lipschitz constant of F in x~ on a set (Lemma 3) [cost per x~ unit]"),
    ("c", "min(q_i, r_i), Lemma 4's constant [cost per x~ unit^2]"),
    ("xi", "the disturbance: true x~_(k+1) minus the nominal prediction [x~ units]"),
    ("w", "the target's image motion, unknown to the NMPC; |w|_inf its largest [1/s]"),
    (
        "e(k+i|k)",
        "|x~_(k+i) - x^(k+i|k)|, the error of a prediction i steps ahead [x~ units]",
    ),
    ("i, k", "the prediction step and the control step [steps]"),
    ("h", "the local controller of Assumption 2, h = -lambda g_free^+ e [m/s, rad/s]"),
    ("g_free^+", "the pseudo-inverse of g on the drone's free twist components [-]"),
    ("lambda", "the IBVS gain of h; in the hover table, an eigenvalue [1/s]"),
    ("eps_0", "the radius of E_N in |e| [x~ units]"),
    ("E", "the terminal cost e'Pe [cost]"),
    ("E(f)", "E at the next state f(x~, h) [cost]"),
    ("E_N", "the set |e| <= eps_0 on which h acts (Assumption 1) [-]"),
    ("E_f", "the terminal set E <= a_eps (Assumption 5) [-]"),
    ("a_eps", "max(p_i) eps_0^2, the level of E_f [cost]"),
    ("a_eps_f", "a level in (0, a_eps), here a_eps / 2 [cost]"),
    (
        "L_E",
        "2 eps_0 sigma_max(P), the Lipschitz constant of E on E_N [cost per x~ unit]",
    ),
    ("xi_max", "the largest xi the feasibility condition admits [x~ units]"),
    ("x^(k+i|k)", "the NMPC's prediction at step k of x~ at step k+i [as x~]"),
    ("m, Ixx, Iyy, Izz", "the vehicle's mass [kg] and principal inertias I [kg m^2]"),
    ("A[i,j], B[i,j]", "entries of the plant's linear model at hover [SI]"),
    ("J*", "the NMPC's optimal cost at a step [cost]"),
    ("Delta J*", "J* at a step minus J* at the step before [cost]"),
    ("m (Lemma 5)", "Lemma 5 bounds Delta J* from k-1 to k+m; here m = 0 [steps]"),
    ("L_z0", "Lemma 5's constant for m = 0 [cost per x~ unit]"),
    ("F_lower", "Lemma 4's lower bound c |x~|^2 of F [cost]"),
    ("k (section 4)", "the smallest scale of P for which the SOS program passes [-]"),
)


# ------------------------------------------------------------ opening


def _header(report: VerificationReport) -> str:
    config, options = report.config, report.options
    barriers = config.barriers
    vehicle = config.vehicle
    intrinsics = config.intrinsics
    fov = ", ".join(number(b) for b in barriers.fov_bounds)
    configuration = paragraph(
        f"The NMPC's `MpcConfig`: horizon {config.horizon}, dt {config.dt} s, "
        f"Q {config.Q.tolist()}, R {list(config.mpc.R)}, P {config.P.tolist()}, "
        f"nu_max {config.nu_max.tolist()}, dof {config.mpc.dof}; barriers: field "
        f"of view [{fov}] (the {intrinsics.width} x {intrinsics.height} px "
        f"camera's image), gamma {list(barriers.gamma)}, area bounds "
        f"{list(barriers.area_bounds)}, delta {barriers.delta}. Depth "
        f"{config.depth} m; desired polygon: regular {config.vertex_count}-gon "
        f"of radius {config.desired_radius}. Vehicle: mass {vehicle.mass} kg, "
        f"arm {vehicle.arm_length} m, with its cascaded PID. Seed {options.seed}."
    )
    timings = ", ".join(f"{k} {v:.1f} s" for k, v in report.timings.items())
    return blocks(
        "# Verification of the paper's claims",
        f"Configuration checked: {config.name}.",
        configuration,
        f"Time per section: {timings}.",
    )


def _glossary() -> str:
    lines = [f"- `{symbol}`: {meaning}" for symbol, meaning in GLOSSARY]
    return blocks("## Glossary", "\n".join(lines))


def _summary(report: VerificationReport) -> str:
    g = report.g_derivation
    lines = [
        f"- g: symbolic derivation = closed form for every entry "
        f"({yes_no(g.closed_form_exact)}); printed entries wrong: "
        f"{', '.join(g.paper_disagreeing_entries)}; printed/exact = 18 A to "
        f"{g.row3_ratio_relative_error:.0e}."
    ]
    for lemma, symbol, rows in (
        ("Lemma 2", "L_f", [row.bounds for row in report.lemma2.rows]),
        ("Lemma 3", "L_F", report.lemma3.rows),
    ):
        lines += [
            f"- {lemma}, {b.name}: paper {symbol} {number(b.paper)}, true in "
            f"[{number(b.lower)}, {number(b.upper)}]: {b.verdict().split(':')[0]}."
            for b in rows
        ]
    lemma4 = report.lemma4
    lines.append(
        f"- Lemma 4 as printed: min F - c|x~|^2 = {number(lemma4.paper_margin)} "
        f"(fails at x~_des); error form: min {number(lemma4.error_margin)} (holds)."
    )
    lemma1 = report.lemma1
    lines.append(
        f"- Lemma 1: {yes_no(lemma1.paper.holds, 'holds', 'FAILS')}; measured "
        f"e(k+n|k) is {number(lemma1.ratio_at_n)} of the bound."
    )
    f = report.feasibility
    lines.append(
        f"- Feasibility bound: xi_max = {number(f.xi_max_paper)} (paper L_f), "
        f"<= {number(f.xi_max_lower)} (true L_f); measured xi {number(f.xi_measured)}: "
        f"{yes_no(f.satisfied_paper, 'satisfied', 'violated')}, yet the loops ran."
    )
    hover = report.hover.nominal
    lines.append(
        f"- Plant + PID at hover: {yes_no(hover.stable, 'stable', 'NOT stable')}, "
        f"slowest pole {number(hover.reduced_eigenvalues.real.max())} /s, least "
        f"damping {number(hover.damping.min(), 3)}."
    )
    iss = report.iss
    lines.append(
        f"- J* (Lemma 5): decreased on {100 * iss.fraction_decreasing:.0f} % of "
        f"{iss.steps} steps, largest increase {number(iss.largest_increase)}; "
        f"bound exceeded {iss.violations} times (L_z0 = {number(iss.L_z0)}: vacuous)."
    )
    no_h = " (P <= Q: no h can work)" if report.assumption2.P_below_Q else ""
    lines += [
        f"- Assumption 2, IBVS lambda = {number(row.gain)}: holds on "
        f"{100 * row.sampled.fraction_holding:.0f} % of samples{no_h}; SOS on the "
        f"surrogate passes iff P is scaled by >= {number(row.sos.P_scale_needed)} "
        f"(exact k of the LMI)."
        for row in report.assumption2.rows
    ]
    return blocks("## Summary", "\n".join(lines))


def render_markdown(report: VerificationReport) -> str:
    """The report's Markdown text.

    Args:
        report: the typed findings.

    Returns:
        The text: the configuration, the glossary, the summary, then one
        section per entry of :data:`SECTION_TITLES`; it ends with a newline.
    """
    return (
        blocks(
            _header(report),
            _glossary(),
            _summary(report),
            section_symbolic(report),
            section_lipschitz(report),
            section_disturbance(report),
            section_stability(report),
        )
        + "\n"
    )


def side_files(report: VerificationReport) -> dict[str, str]:
    """Texts the report refers to but does not show in full.

    Args:
        report: the typed findings.

    Returns:
        File name -> text: the derived g_34 (``DERIVED_G34_FILE``).
    """
    return {DERIVED_G34_FILE: report.g_derivation.derived_g34 + "\n"}
