"""The verification report as Markdown: pure formatting of typed findings.

:func:`render_markdown` turns a :class:`~analysis.report.VerificationReport`
into the report's text; no study runs here. The report opens with the
configuration it checks and a :data:`GLOSSARY` of every symbol it uses,
then a summary and the sections :data:`SECTION_TITLES`. Prose is wrapped
at :data:`LINE_WIDTH` characters; an expression too long to read in place
is shortened, with the full text in a side file (:func:`side_files`).
"""

from __future__ import annotations

import re
import textwrap
from typing import TYPE_CHECKING

import numpy as np

from analysis.hover import POSITION_AND_YAW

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

SECTION_TITLES = (
    "## 1. Symbolic derivation of g(x~; s)",
    "## 2. Lipschitz constants (Lemmas 2, 3, 4)",
    "## 3. Prediction error (Lemma 1) and the feasibility bound on xi",
    "## 4. Stability",
)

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

# Prose paragraphs are wrapped at this many characters.
LINE_WIDTH = 88

# The side file of the derived g_34, and how much of it the report shows.
DERIVED_G34_FILE = "derived_g34_N3.txt"
SHOWN_EXPRESSION_CHARACTERS = 120

# A word that Markdown would read as a list, quote, heading or rule marker
# at the start of a line: it is kept on the line of the word before it.
_LINE_START_HAZARD = re.compile(r"^([-+*_=]+|>.*|#+|\d+[.)])$")


def _paragraph(text: str) -> str:
    """``text`` wrapped at :data:`LINE_WIDTH`, no line opening with a marker."""
    words = []
    for word in text.split():
        if words and _LINE_START_HAZARD.match(word):
            words[-1] += "\0" + word
        else:
            words.append(word)
    lines = textwrap.wrap(
        " ".join(words), LINE_WIDTH, break_long_words=False, break_on_hyphens=False
    )
    return "\n".join(line.replace("\0", " ") for line in lines)


def _table(headers, rows) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _g(x, digits=4) -> str:
    return f"{x:.{digits}g}"


def _yes(flag: bool, yes: str = "yes", no: str = "NO") -> str:
    return yes if flag else no


def _blocks(*blocks: str) -> str:
    return "\n\n".join(blocks)


def _shortened(expression: str) -> str:
    if len(expression) <= SHOWN_EXPRESSION_CHARACTERS:
        return expression
    return expression[:SHOWN_EXPRESSION_CHARACTERS].rsplit(" ", 1)[0] + " ..."


# ------------------------------------------------------------ opening


def _header(report: VerificationReport) -> str:
    config, options = report.config, report.options
    barriers = config.barriers
    vehicle = config.vehicle
    intrinsics = config.intrinsics
    fov = ", ".join(_g(b) for b in barriers.fov_bounds)
    configuration = _paragraph(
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
    return _blocks(
        "# Verification of the paper's claims",
        f"Configuration checked: {config.name}.",
        configuration,
        f"Time per section: {timings}.",
    )


def _glossary() -> str:
    lines = [f"- `{symbol}`: {meaning}" for symbol, meaning in GLOSSARY]
    return _blocks("## Glossary", "\n".join(lines))


def _summary(report: VerificationReport) -> str:
    g = report.g_derivation
    lines = [
        f"- g: symbolic derivation = closed form for every entry "
        f"({_yes(g.closed_form_exact)}); printed entries wrong: "
        f"{', '.join(g.paper_disagreeing_entries)}; printed/exact = 18 A to "
        f"{g.row3_ratio_relative_error:.0e}."
    ]
    for lemma, symbol, rows in (
        ("Lemma 2", "L_f", [row.bounds for row in report.lemma2.rows]),
        ("Lemma 3", "L_F", report.lemma3.rows),
    ):
        lines += [
            f"- {lemma}, {b.name}: paper {symbol} {_g(b.paper)}, true in "
            f"[{_g(b.lower)}, {_g(b.upper)}]: {b.verdict().split(':')[0]}."
            for b in rows
        ]
    lemma4 = report.lemma4
    lines.append(
        f"- Lemma 4 as printed: min F - c|x~|^2 = {_g(lemma4.paper_margin)} "
        f"(fails at x~_des); error form: min {_g(lemma4.error_margin)} (holds)."
    )
    lemma1 = report.lemma1
    lines.append(
        f"- Lemma 1: {_yes(lemma1.paper.holds, 'holds', 'FAILS')}; measured "
        f"e(k+n|k) is {_g(lemma1.ratio_at_n)} of the bound."
    )
    f = report.feasibility
    lines.append(
        f"- Feasibility bound: xi_max = {_g(f.xi_max_paper)} (paper L_f), "
        f"<= {_g(f.xi_max_lower)} (true L_f); measured xi {_g(f.xi_measured)}: "
        f"{_yes(f.satisfied_paper, 'satisfied', 'violated')}, yet the loops ran."
    )
    hover = report.hover.nominal
    lines.append(
        f"- Plant + PID at hover: {_yes(hover.stable, 'stable', 'NOT stable')}, "
        f"slowest pole {_g(hover.reduced_eigenvalues.real.max())} /s, least "
        f"damping {_g(hover.damping.min(), 3)}."
    )
    iss = report.iss
    lines.append(
        f"- J* (Lemma 5): decreased on {100 * iss.fraction_decreasing:.0f} % of "
        f"{iss.steps} steps, largest increase {_g(iss.largest_increase)}; "
        f"bound exceeded {iss.violations} times (L_z0 = {_g(iss.L_z0)}: vacuous)."
    )
    no_h = " (P <= Q: no h can work)" if report.assumption2.P_below_Q else ""
    lines += [
        f"- Assumption 2, IBVS lambda = {_g(row.gain)}: holds on "
        f"{100 * row.sampled.fraction_holding:.0f} % of samples{no_h}; SOS on the "
        f"surrogate passes iff P is scaled by >= {_g(row.sos.P_scale_needed)} "
        f"(exact k of the LMI)."
        for row in report.assumption2.rows
    ]
    return _blocks("## Summary", "\n".join(lines))


# ------------------------------------------------------------ section 1


def _section_symbolic(report: VerificationReport) -> str:
    g = report.g_derivation
    rows = [
        [
            c.N,
            f"{int(c.agrees_with_exact.sum())}/24",
            f"{int(c.agrees_with_paper.sum())}/24",
            ", ".join(c.paper_disagreeing_entries()) or "none",
        ]
        for c in g.comparisons
    ]
    ratio_rows = [
        [
            _g(r.signed_area),
            _g(r.ratio_g34, 8),
            _g(r.ratio_g35, 8),
            _g(r.eighteen_area, 8),
        ]
        for r in g.ratios
    ]
    return _blocks(
        SECTION_TITLES[0],
        _paragraph(
            "g = (dx~/ds) L(s, Z) derived with `pydrake.symbolic` from symbolic "
            "vertices (vertex mean, shoelace area, angle terms of `model.polygon`) "
            "and compared *exactly* (numerators of rational functions) with the "
            "closed form `feature_interaction_matrix` and with the matrix as "
            "printed (`paper_feature_interaction_matrix`)."
        ),
        _table(
            [
                "N",
                "entries = closed form",
                "entries = printed",
                "printed entries that are wrong",
            ],
            rows,
        ),
        _paragraph(
            "Row 3 (log-area), exact: `g_34 = 3 y_c = (1/(2A)) sum (y_j + y_{j+1}) "
            "d_j`, `g_35 = -3 x_c`, with the signed area A and the *area* "
            "centroid; printed: `g_34 = 9 sum (y_j + y_{j+1}) d_j`, `g_35 = -9 "
            "sum (x_j + x_{j+1}) d_j`. The derived g_34 for N = 3, as "
            f"`pydrake.symbolic` gives it ({len(g.derived_g34)} characters; "
            f"in full in `{DERIVED_G34_FILE}`), begins:"
        ),
        f"    {_shortened(g.derived_g34)}",
        "Printed / exact on random quadrilaterals (the ratio should be 18 A):",
        _table(["signed area A", "g_34 ratio", "g_35 ratio", "18 A"], ratio_rows),
        f"Largest relative gap between the ratio and 18 A: "
        f"{g.row3_ratio_relative_error:.1e}.",
    )


# ------------------------------------------------------------ section 2


def _section_lipschitz(report: VerificationReport) -> str:
    config, lemma2, lemma3 = report.config, report.lemma2, report.lemma3
    lemma2_rows = []
    for row in lemma2.rows:
        b, E1 = row.bounds, row.angle_denominator
        lemma2_rows.append(
            [
                row.box.name,
                f"[{_g(row.area.lo)}, {_g(row.area.hi)}]",
                f"[{_g(E1[0])}, {_g(E1[1])}]",
                _g(b.paper),
                _g(b.lower),
                _g(b.upper),
                b.leaves,
                b.verdict(),
            ]
        )
    lemma3_rows = [
        [b.name, _g(b.paper), _g(b.lower), _g(b.upper), b.leaves, b.verdict()]
        for b in lemma3.rows
    ]
    lemma4_rows = [
        [
            row.name,
            _g(row.c),
            _g(row.paper_margin),
            np.array2string(row.paper_argmin, precision=3),
            _g(row.error_margin),
        ]
        for row in report.lemma4.rows
    ]
    return _blocks(
        SECTION_TITLES[1],
        "### Lemma 2: L_f of the nominal discrete map [s, x~] -> f",
        _paragraph(
            f"Boxes: each vertex coordinate within the stated radius of a "
            f"polygon, inputs within the limits of the NMPC "
            f"(nu_max = {config.nu_max.tolist()}, zero on the components the "
            f"drone does not move), Z = {config.depth} m, dt = {config.dt} s. "
            f"Lower bound: the largest spectral norm of the Jacobian over "
            f"{lemma2.samples} seeded samples, then L-BFGS-B from the "
            f"best five. Upper bound: interval arithmetic (outward rounding) on "
            f"the symbolic Jacobian entries over sub-boxes of the vertices, at "
            f"each corner of the input box (the norm is convex in nu), then "
            f"||J||_2 <= || |J| ||_2 <= ||M||_2; at most "
            f"{lemma2.max_leaves} sub-boxes."
        ),
        _table(
            [
                "box",
                "area A",
                "E1 = x1+x2-2xbar",
                "paper L_f",
                "lower",
                "certified upper",
                "sub-boxes",
                "verdict",
            ],
            lemma2_rows,
        ),
        _paragraph(
            "The paper's L_f depends only on nu_z, w_z, z and dt; the true "
            "constant grows without bound as the area or E1 shrinks (the last "
            "rows), so no finite L_f holds on the whole constraint set unless "
            "|E1| and the area are bounded away from zero. On any box it is at "
            "least 1 (the x~ block of the Jacobian is the identity)."
        ),
        "### Lemma 3: L_F of the stage cost in x~",
        _paragraph(
            "F = e'Qe + nu'R nu + B_x + B_nu; its gradient in x~ is 2Qe + "
            "grad B_x. The paper's L_F = 2 |x~| sigma_max(Q) with |x~| taken "
            "as the largest magnitude of each component over the box. Upper "
            "bound: intervals on 2Qe and on the barrier slope |L'|/L^2 (on a "
            "fine partition of rho), branch and bound."
        ),
        _table(
            ["x~ box", "paper L_F", "lower", "certified upper", "sub-boxes", "verdict"],
            lemma3_rows,
        ),
        "### Lemma 4: F >= min(q, r) |x~|^2",
        _paragraph(
            "Smallest F - c|x~|^2 (as printed) and F - c|x~ - x~_des|^2 (error "
            "form) over the samples (x~_des included):"
        ),
        _table(
            ["x~ box", "c", "min F - c|x~|^2", "at x~", "min F - c|e|^2"],
            lemma4_rows,
        ),
        _paragraph(
            "As printed, Lemma 4 fails wherever x~_des != 0: at x~ = x~_des, "
            "nu = 0 the cost is 0 while c|x~_des|^2 > 0. In the error form it "
            "holds: F - c|e|^2 = e'(Q - cI)e + nu'R nu + B_x + B_nu >= 0, since "
            "B_nu >= 0 and B_x >= 0 when x~_des lies on the barriers' plateau "
            "(then B_x = b_1 + b_2 - 2 >= 0)."
        ),
    )


# ------------------------------------------------------------ section 3


def _section_disturbance(report: VerificationReport) -> str:
    lemma1, feasibility, terminal = (
        report.lemma1,
        report.feasibility,
        report.terminal_set,
    )
    checks = (lemma1.paper, lemma1.sampled, lemma1.unit)
    n = report.config.horizon
    rows = [
        [i, _g(lemma1.paper.worst_error[i]), *(_g(c.bound[i]) for c in checks)]
        for i in range(1, n + 1)
    ]
    spec = lemma1.disturbance
    return _blocks(
        SECTION_TITLES[2],
        _paragraph(
            f"{lemma1.runs} closed loop(s) of {lemma1.steps} steps, NMPC solver "
            f"`{lemma1.solver}`, {100 * lemma1.success_fraction:.0f} % "
            f"successful solves. True image dynamics: the interaction model with "
            f"10 Euler sub-steps a period plus a target motion the NMPC is not "
            f"told of: drift {spec.drift} /s and uniform noise +-{spec.noise} /s "
            f"per vertex (|w|_inf <= {spec.bound()} /s). xi_k is measured as "
            f"the gap between the true x~_(k+1) and the nominal prediction."
        ),
        "### Lemma 1",
        _paragraph(
            f"Each plan replayed open loop on the true system; xi = "
            f"{_g(lemma1.paper.xi)} (largest |xi| met along the replays)."
        ),
        _table(
            [
                "i",
                "largest e(k+i|k)",
                f"bound, L_f = {_g(lemma1.paper.L_f)} (paper)",
                f"bound, L_f = {_g(lemma1.sampled.L_f)} (sampled, nominal box)",
                "bound, L_f = 1",
            ],
            rows,
        ),
        _paragraph(
            f"Lemma 1 {_yes(lemma1.paper.holds, 'holds', 'FAILS')} with the "
            f"paper's L_f; at i = n the measured error is {_g(lemma1.ratio_at_n)} "
            f"of the bound (i = 1 is tight by definition of xi). The bound with "
            f"L_f = 1 (i xi) {_yes(lemma1.unit.holds, 'also holds', 'fails')}: "
            f"the errors grow slower than linearly here, so the geometric growth "
            f"in the lemma is very conservative."
        ),
        "### Feasibility bound on xi (eq. feasibility_condition)",
        _paragraph(
            f"eps_0 = {_g(terminal.eps0)} (half the radius on which the IBVS law "
            f"of section 4 with lambda = {_g(terminal.gain)} /s stays within the "
            f"input limits), a_eps = max(P) eps_0^2 = {_g(terminal.a_eps)}, "
            f"a_eps_f = a_eps/2, L_E = 2 eps_0 sigma_max(P)."
        ),
        _table(
            [
                "xi_max (paper L_f)",
                "xi_max (sampled L_f)",
                "xi measured",
                "satisfied",
                "terminal x^(k+n|k) in E_f",
            ],
            [
                [
                    _g(feasibility.xi_max_paper),
                    _g(feasibility.xi_max_lower),
                    _g(feasibility.xi_measured),
                    _yes(feasibility.satisfied_paper),
                    f"{100 * feasibility.terminal_fraction:.0f} %",
                ]
            ],
        ),
        _paragraph(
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


def _section_stability(report: VerificationReport) -> str:
    hover, iss, terminal = report.hover, report.iss, report.terminal_set
    nominal, vehicle = hover.nominal, hover.vehicle
    order = np.argsort(nominal.reduced_eigenvalues.real)
    eigenvalue_rows = [
        [_eigenvalue(lam), _g(abs(lam)), _g(zeta, 3)]
        for lam, zeta in zip(
            nominal.reduced_eigenvalues[order], nominal.damping[order], strict=True
        )
    ]
    robust_rows = [
        [
            f"x {row.scale}",
            _yes(row.linearization.stable),
            _g(row.linearization.reduced_eigenvalues.real.max()),
            _g(row.linearization.damping.min(), 3),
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
                _g(row.gain),
                _g(row.eps0),
                a2.samples,
                f"{100 * a2.fraction_holding:.0f} %",
                _g(a2.worst_margin),
                _g(a2.P_scale_needed),
            ]
        )
        sos_rows.append(
            [
                _g(row.gain),
                sos.solver,
                _sos_verdict(sos.feasible),
                _g(sos.min_eig),
                _g(sos.P_scale_needed),
                *scaled,
            ]
        )
    p_below_q = report.assumption2.P_below_Q
    return _blocks(
        SECTION_TITLES[3],
        "### Plant + cascaded PID at hover (Drake `Linearize`)",
        _paragraph(
            f"The configured vehicle (mass {vehicle.mass} kg, principal inertias "
            f"{vehicle.inertia_xx}, {vehicle.inertia_yy}, {vehicle.inertia_zz} "
            f"kg m^2) and its PID, zero velocity command, equilibrium residual "
            f"|xdot| = {nominal.residual:.1e}. The {len(POSITION_AND_YAW)} states "
            f"x, y, z, yaw are pure integrators under velocity control "
            f"(eigenvalues 0, as expected); the other "
            f"{nominal.reduced_eigenvalues.size}:"
        ),
        _table(["eigenvalue", "|lambda| [1/s]", "damping ratio"], eigenvalue_rows),
        _paragraph(
            f"{_yes(nominal.stable, 'Stable', 'NOT stable')}: all of them in the "
            f"open left half plane; slowest "
            f"{_g(-nominal.reduced_eigenvalues.real.max())} /s, least damping "
            f"{_g(nominal.damping.min(), 3)}."
        ),
        "Mass and inertia of the flown vehicle off the PID's model:",
        _table(["m, I scale", "stable", "max Re", "least damping"], robust_rows),
        _paragraph(
            "The plant's linear model at hover with mass m and principal "
            "inertias Ixx, Iyy, Izz as symbols (`ToSymbolic`, symbolic numeric "
            "parameters, symbolic Jacobian; state order x, y, z, roll, pitch, "
            "yaw, then rates; nonzero entries):"
        ),
        "    " + "\n    ".join(entries),
        "### J* as an ISS Lyapunov function (Lemma 5, m = 0)",
        _paragraph(
            f"{iss.steps} consecutive successful solves: J* decreased on "
            f"{100 * iss.fraction_decreasing:.0f} % of the steps; largest "
            f"increase {_g(iss.largest_increase)}. Lemma 5's bound "
            f"L_z0 e(k|k-1) - F_lower(x~_(k-1)) with L_z0 = "
            f"{_g(iss.L_z0)} (paper's L_f and L_F, L_E = {_g(terminal.L_E)}) was "
            f"exceeded {iss.violations} times; the largest Delta J* / "
            f"bound where the bound is positive is "
            f"{_g(iss.largest_bound_use)}: the bound is valid here but "
            f"vacuous (L_f^(n-1) makes it huge)."
        ),
        "### Assumption 2 with the IBVS law h = -lambda g_free^+ e, E = e'Pe",
        _paragraph(
            "Sampled on the model (Euler step, exact g, full F with both "
            "barriers), polygons near the desired one with |e| <= eps_0 (eps_0: "
            "half the radius keeping h within the input limits):"
        ),
        _table(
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
        _paragraph(
            "Sum of squares on the polynomial surrogate (g frozen at the desired "
            "polygon, B_x = 0 on the plateau, B_nu replaced by its quadratic "
            "upper bound on the ball). The surrogate's condition is a "
            "homogeneous quadratic form in e, so the SOS program is an LMI; k is "
            "the exact smallest scale of P for which it passes:"
        ),
        _table(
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
        _paragraph(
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


def render_markdown(report: VerificationReport) -> str:
    """The report's Markdown text.

    Args:
        report: the typed findings.

    Returns:
        The text: the configuration, the glossary, the summary, then one
        section per entry of :data:`SECTION_TITLES`; it ends with a newline.
    """
    return (
        _blocks(
            _header(report),
            _glossary(),
            _summary(report),
            _section_symbolic(report),
            _section_lipschitz(report),
            _section_disturbance(report),
            _section_stability(report),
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
