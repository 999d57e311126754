"""The verification report: every check of the paper's claims, as Markdown.

:func:`build_report` runs the studies of this package on one
:class:`~analysis.config.VerificationConfig` and returns the report text
and a dictionary of the headline figures (what the tests pin). Sections:

1. symbolic derivation of g (:mod:`analysis.symbolic_g`);
2. Lipschitz constants, Lemmas 2 to 4 (:mod:`analysis.lipschitz`);
3. prediction error (Lemma 1) and the feasibility bound on the
   disturbance (:mod:`analysis.closed_loop`, :mod:`analysis.disturbance`);
4. stability: plant + PID at hover, J* along the NMPC loops (Lemma 5),
   Assumption 2 (:mod:`analysis.stability`).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from analysis.closed_loop import DisturbanceSpec, run_closed_loop
from analysis.config import VerificationConfig, desired_polygon
from analysis.disturbance import check_feasibility, check_lemma1
from analysis.lipschitz import (
    StateBox,
    VertexBox,
    check_stage_cost_lower_bound,
    discrete_map_lipschitz,
    stage_cost_lipschitz,
)
from analysis.stability import (
    POSITION_AND_YAW,
    check_assumption_2,
    check_iss,
    hover_linearization,
    ibvs_gain_matrix,
    parametric_plant_linearization,
    sos_assumption_2,
)
from analysis.symbolic_g import compare_g, row3_ratio_on_samples
from systems.quadrotor_plant import QuadrotorParams

__all__ = ["ReportOptions", "SECTION_TITLES", "build_report"]

SECTION_TITLES = (
    "## 1. Symbolic derivation of g(x~; s)",
    "## 2. Lipschitz constants (Lemmas 2, 3, 4)",
    "## 3. Prediction error (Lemma 1) and the feasibility bound on xi",
    "## 4. Stability",
)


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


def _table(headers, rows) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _g(x, digits=4) -> str:
    return f"{x:.{digits}g}"


# ------------------------------------------------------------ section 1


def _section_symbolic(options, findings):
    rows, all_exact, paper_bad = [], True, set()
    for N in options.vertex_counts:
        c = compare_g(N)
        all_exact &= bool(c.agrees_with_exact.all())
        bad = [f"g_{i + 1}{j + 1}" for i, j in np.argwhere(~c.agrees_with_paper)]
        paper_bad.update(bad)
        rows.append(
            [
                N,
                f"{int(c.agrees_with_exact.sum())}/24",
                f"{int(c.agrees_with_paper.sum())}/24",
                ", ".join(bad) or "none",
            ]
        )
    ratios = row3_ratio_on_samples(4, count=4, seed=options.seed)
    ratio_rows = [
        [_g(r["signed_area"]), _g(r["ratio_g34"], 8), _g(r["ratio_g35"], 8),
         _g(r["eighteen_area"], 8)]
        for r in ratios
    ]  # fmt: skip
    ratio_error = max(abs(r["ratio_g34"] / r["eighteen_area"] - 1.0) for r in ratios)
    findings["g_closed_form_exact"] = all_exact
    findings["g_paper_disagreeing_entries"] = sorted(paper_bad)
    findings["g_row3_ratio_relative_error"] = ratio_error
    derived = compare_g(3).derived_row3
    text = [
        SECTION_TITLES[0],
        "",
        "g = (dx~/ds) L(s, Z) derived with `pydrake.symbolic` from symbolic "
        "vertices (vertex mean, shoelace area, angle terms of `model.polygon`) "
        "and compared *exactly* (numerators of rational functions) with the "
        "closed form `feature_interaction_matrix` and with the matrix as "
        "printed (`paper_feature_interaction_matrix`).",
        "",
        _table(
            [
                "N",
                "entries = closed form",
                "entries = printed",
                "printed entries that are wrong",
            ],
            rows,
        ),  # fmt: skip
        "",
        "Row 3 (log-area), exact: `g_34 = 3 y_c = (1/(2A)) sum (y_j + y_{j+1}) "
        "d_j`, `g_35 = -3 x_c`, with the signed area A and the *area* centroid; "
        "printed: `g_34 = 9 sum (y_j + y_{j+1}) d_j`, `g_35 = -9 sum (x_j + "
        "x_{j+1}) d_j`. The derived g_34 for N = 3, as `pydrake.symbolic` "
        "gives it:",
        "",
        f"    {derived[0]}",
        "",
        "Printed / exact on random quadrilaterals (the ratio should be 18 A):",
        "",
        _table(["signed area A", "g_34 ratio", "g_35 ratio", "18 A"], ratio_rows),
        "",
        f"Largest relative gap between the ratio and 18 A: {ratio_error:.1e}.",
    ]
    return "\n".join(text)


# ------------------------------------------------------------ section 2


def _vertex_boxes(config):
    nu = config.nu_max.copy()
    nu[[p for p in range(6) if p not in config.free_components]] = 0.0
    r = config.desired_radius
    N = config.vertex_count

    def box(name, vertices, radius):
        return VertexBox(name, vertices, radius, nu, config.depth, config.dt)

    # Phase 0.714 rad puts x_1 + x_2 - 2 xbar near 0.05 for a square.
    singular_phase = 0.714 if N == 4 else 0.3
    return [
        box("desired polygon, +-0.02", desired_polygon(N, r), 0.02),
        box("desired polygon, +-0.05", desired_polygon(N, r), 0.05),
        box("small (area near sigma_min)", desired_polygon(N, 0.17), 0.01),
        box("near the image corner",
            desired_polygon(N, 0.25) + np.array([1.0, 0.6]), 0.02),
        box("tan(a) near singular", desired_polygon(N, r, singular_phase), 0.005),
    ]  # fmt: skip


def _state_boxes(config):
    b = config.barriers
    x0, x1, y0, y1 = b.fov_bounds
    gx, gy = b.gamma
    a0, a1 = b.area_bounds
    tan_max = 1.0 + abs(config.x_desired()[3])
    boxes = []
    for name, rho in (
        ("plateau (rho >= 1)", 1.0),
        ("into the margins (rho >= 0.2)", 0.2),
        ("near the boundary (rho >= 0.02)", 0.02),
    ):
        boxes.append(
            StateBox(
                name,
                np.array(
                    [x0 + rho * gx, y0 + rho * gy, np.log(a0 + rho * b.delta), -tan_max]
                ),
                np.array(
                    [x1 - rho * gx, y1 - rho * gy, np.log(a1 - rho * b.delta), tan_max]
                ),
            )  # fmt: skip
        )
    return boxes


def _section_lipschitz(config, options, findings):
    rows, brackets = [], []
    for k, box in enumerate(_vertex_boxes(config)):
        res = discrete_map_lipschitz(
            box, options.lipschitz_samples, options.seed + k, options.lipschitz_leaves
        )
        area = box.area_range()
        E1 = box.angle_denominator_range()
        brackets.append((res.lower, res.upper))
        findings.setdefault("L_f_verdicts", []).append((box.name, res))
        rows.append(
            [box.name, f"[{_g(area.lo)}, {_g(area.hi)}]",
             f"[{_g(E1[0])}, {_g(E1[1])}]", _g(res.paper), _g(res.lower),
             _g(res.upper), res.leaves, res.verdict()]
        )  # fmt: skip
    findings["L_f_brackets"] = brackets
    findings["L_f_paper"] = res.paper
    findings["L_f_lower_nominal"] = brackets[0][0]
    stage_rows, stage_brackets, lemma4_rows = [], [], []
    for k, box in enumerate(_state_boxes(config)):
        res = stage_cost_lipschitz(
            box, config, options.lipschitz_samples, options.seed + k,
            options.stage_cost_leaves,
        )  # fmt: skip
        stage_brackets.append((res.lower, res.upper))
        findings.setdefault("L_F_verdicts", []).append((box.name, res))
        stage_rows.append(
            [box.name, _g(res.paper), _g(res.lower), _g(res.upper), res.leaves,
             res.verdict()]
        )  # fmt: skip
        l4 = check_stage_cost_lower_bound(
            box, config, options.lipschitz_samples, options.seed + k
        )
        lemma4_rows.append(
            [box.name, _g(l4["c"]), _g(l4["paper_margin"]),
             np.array2string(l4["paper_argmin"], precision=3),
             _g(l4["error_margin"])]
        )  # fmt: skip
        if k == 0:
            findings["L_F_plateau"] = (res.paper, res.lower, res.upper)
            findings["lemma4_paper_margin"] = l4["paper_margin"]
            findings["lemma4_error_margin"] = l4["error_margin"]
    findings["L_F_brackets"] = stage_brackets
    text = [
        SECTION_TITLES[1],
        "",
        "### Lemma 2: L_f of the nominal discrete map [s, x~] -> f",
        "",
        f"Boxes: each vertex coordinate within the stated radius of a "
        f"polygon, inputs within the limits of the NMPC "
        f"(nu_max = {config.nu_max.tolist()}, zero on the components the "
        f"drone does not move), Z = {config.depth} m, dt = {config.dt} s. "
        f"Lower bound: the largest spectral norm of the Jacobian over "
        f"{options.lipschitz_samples} seeded samples, then L-BFGS-B from the "
        f"best five. Upper bound: interval arithmetic (outward rounding) on "
        f"the symbolic Jacobian entries over sub-boxes of the vertices, at "
        f"each corner of the input box (the norm is convex in nu), then "
        f"||J||_2 <= || |J| ||_2 <= ||M||_2; at most "
        f"{options.lipschitz_leaves} sub-boxes.",
        "",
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
            rows,
        ),  # fmt: skip
        "",
        "The paper's L_f depends only on nu_z, w_z, z and dt; the true "
        "constant grows without bound as the area or E1 shrinks (the last "
        "rows), so no finite L_f holds on the whole constraint set unless "
        "|E1| and the area are bounded away from zero. On any box it is at "
        "least 1 (the x~ block of the Jacobian is the identity).",
        "",
        "### Lemma 3: L_F of the stage cost in x~",
        "",
        "F = e'Qe + nu'R nu + B_x + B_nu; its gradient in x~ is 2Qe + "
        "grad B_x. The paper's L_F = 2 |x~| sigma_max(Q) with |x~| taken "
        "as the largest magnitude of each component over the box. Upper "
        "bound: intervals on 2Qe and on the barrier slope |L'|/L^2 (on a fine "
        "partition of rho), branch and bound.",
        "",
        _table(
            ["x~ box", "paper L_F", "lower", "certified upper", "sub-boxes", "verdict"],
            stage_rows,
        ),  # fmt: skip
        "",
        "### Lemma 4: F >= min(q, r) |x~|^2",
        "",
        "Smallest F - c|x~|^2 (as printed) and F - c|x~ - x~_des|^2 (error "
        "form) over the samples (x~_des included):",
        "",
        _table(
            ["x~ box", "c", "min F - c|x~|^2", "at x~", "min F - c|e|^2"],
            lemma4_rows,
        ),
        "",
        "As printed, Lemma 4 fails wherever x~_des != 0: at x~ = x~_des, "
        "nu = 0 the cost is 0 while c|x~_des|^2 > 0. In the error form it "
        "holds: F - c|e|^2 = e'(Q - cI)e + nu'R nu + B_x + B_nu >= 0, since "
        "B_nu >= 0 and B_x >= 0 when x~_des lies on the barriers' plateau "
        "(then B_x = b_1 + b_2 - 2 >= 0).",
    ]
    return "\n".join(text)


# ------------------------------------------------------------ section 3


def _closed_loops(config, options):
    mpc = dataclasses.replace(
        config.mpc, solver=options.nmpc_solver,
        max_solve_time=options.nmpc_max_solve_time,
    )  # fmt: skip
    loop_config = dataclasses.replace(config, mpc=mpc)
    return [
        run_closed_loop(
            loop_config,
            DisturbanceSpec(seed=options.seed + k),
            options.closed_loop_steps,
            start_seed=options.seed + k,
        )
        for k in range(options.closed_loop_runs)
    ]


def _terminal_radius(config, gain):
    """eps_0: half the radius on which h keeps within the input limits."""
    K = ibvs_gain_matrix(config, gain)
    norms = np.linalg.norm(K, axis=1)
    free = norms > 0
    return 0.5 * float(np.min(config.nu_max[free] / norms[free]))


def _section_disturbance(config, options, records, findings):
    L_paper = findings["L_f_paper"]
    L_lower = findings["L_f_lower_nominal"]
    lemma1 = [check_lemma1(records, L) for L in (L_paper, L_lower, 1.0)]
    eps0 = _terminal_radius(config, 1.0)
    feasibility = check_feasibility(
        records, L_paper, L_lower, config.horizon, eps0, config.P
    )
    findings["lemma1_holds_paper"] = lemma1[0].holds
    findings["feasibility"] = feasibility
    success = np.concatenate([r.success for r in records])
    n = config.horizon
    rows = [
        [i, _g(lemma1[0].worst_error[i]), _g(lemma1[0].bound[i]),
         _g(lemma1[1].bound[i]), _g(lemma1[2].bound[i])]
        for i in range(1, n + 1)
    ]  # fmt: skip
    ratio = lemma1[0].worst_error[n] / lemma1[0].bound[n]
    findings["lemma1_ratio_at_n"] = ratio
    spec = DisturbanceSpec()
    text = [
        SECTION_TITLES[2],
        "",
        f"{len(records)} closed loop(s) of {options.closed_loop_steps} steps, "
        f"NMPC solver `{options.nmpc_solver}`, {100 * success.mean():.0f} % "
        f"successful solves. True image dynamics: the interaction model with "
        f"10 Euler sub-steps a period plus a target motion the NMPC is not "
        f"told of: drift {spec.drift} /s and uniform noise +-{spec.noise} /s "
        f"per vertex (|w|_inf <= {spec.bound()} /s). xi_k is measured as "
        f"the gap between the true x~_(k+1) and the nominal prediction.",
        "",
        "### Lemma 1",
        "",
        f"Each plan replayed open loop on the true system; xi = "
        f"{_g(lemma1[0].xi)} (largest |xi| met along the replays).",
        "",
        _table(
            [
                "i",
                "largest e(k+i|k)",
                f"bound, L_f = {_g(L_paper)} (paper)",
                f"bound, L_f = {_g(L_lower)} (sampled, nominal box)",
                "bound, L_f = 1",
            ],
            rows,
        ),  # fmt: skip
        "",
        f"Lemma 1 {'holds' if lemma1[0].holds else 'FAILS'} with the paper's "
        f"L_f; at i = n the measured error is {_g(ratio)} of the bound "
        f"(i = 1 is tight by definition of xi). The bound with L_f = 1 "
        f"(i xi) {'also holds' if lemma1[2].holds else 'fails'}: the errors "
        f"grow slower than linearly here, so the geometric growth in the "
        f"lemma is very conservative.",
        "",
        "### Feasibility bound on xi (eq. feasibility_condition)",
        "",
        f"eps_0 = {_g(eps0)} (half the radius on which the IBVS law of "
        f"section 4 with lambda = 1 /s stays within the input limits), "
        f"a_eps = max(P) eps_0^2 = {_g(feasibility.a_eps)}, a_eps_f = a_eps/2, "
        f"L_E = 2 eps_0 sigma_max(P).",
        "",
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
                    "yes" if feasibility.satisfied_paper else "NO",
                    f"{100 * feasibility.terminal_fraction:.0f} %",
                ]
            ],
        ),  # fmt: skip
        "",
        "A larger L_f gives a smaller xi_max, and the true L_f is at least "
        "the sampled lower bound, so the true admissible xi is at most the "
        "second figure: the runs violate the condition whatever the true "
        "constant. The bound shrinks like L_f^-(n-1): with n = "
        f"{n} it admits almost no disturbance, far below what the loops met "
        "(and met without losing the target), so the condition is "
        "sufficient at best and says little about this controller.",
    ]
    return "\n".join(text)


# ------------------------------------------------------------ section 4


def _sos_with_scaled_P(config, gain, radius, scale):
    scaled = dataclasses.replace(
        config, mpc=dataclasses.replace(config.mpc, P=tuple(config.P * scale))
    )
    return (
        "feasible"
        if sos_assumption_2(scaled, gain, radius)["feasible"]
        else ("infeasible")
    )


def _section_stability(config, options, records, findings):
    params = QuadrotorParams.iris()
    hover = hover_linearization(params)
    findings["hover_stable"] = hover.stable
    findings["hover"] = hover
    order = np.argsort(hover.reduced_eigenvalues.real)
    eig_rows = [
        [f"{lam.real:.4g} {'+' if lam.imag >= 0 else '-'} {abs(lam.imag):.3g}j",
         _g(abs(lam)), _g(zeta, 3)]
        for lam, zeta in zip(
            hover.reduced_eigenvalues[order], hover.damping[order], strict=True
        )
    ]  # fmt: skip
    robust_rows = []
    for scale in (0.7, 1.3):
        flown = dataclasses.replace(
            params, mass=params.mass * scale,
            inertia_xx=params.inertia_xx * scale,
            inertia_yy=params.inertia_yy * scale,
            inertia_zz=params.inertia_zz * scale,
        )  # fmt: skip
        h = hover_linearization(params, plant_params=flown)
        robust_rows.append(
            [f"x {scale}", "yes" if h.stable else "NO",
             _g(h.reduced_eigenvalues.real.max()), _g(h.damping.min(), 3)]
        )  # fmt: skip
    A, B, symbols = parametric_plant_linearization(params)
    entries = [
        f"A[{i},{j}] = {A[i, j]}"
        for i in range(12)
        for j in range(12)
        if not A[i, j].EqualTo(0.0)
    ] + [
        f"B[{i},{j}] = {B[i, j]}"
        for i in range(12)
        for j in range(4)
        if not B[i, j].EqualTo(0.0)
    ]
    L_F = findings["L_F_plateau"][0]
    eps0 = _terminal_radius(config, 1.0)
    L_E = 2.0 * eps0 * float(np.max(config.P))
    c_lower = min(min(config.Q), min(config.mpc.R))
    iss_paper = check_iss(
        records, findings["L_f_paper"], L_F, L_E, config.horizon, c_lower
    )
    findings["iss"] = iss_paper
    p_below_q = bool(np.all(config.P <= config.Q))
    findings["P_below_Q"] = p_below_q
    a2_rows, sos_rows = [], []
    for gain in options.ibvs_gains:
        radius = _terminal_radius(config, gain)
        a2 = check_assumption_2(
            config, gain, radius, options.assumption2_samples, options.seed
        )
        sos = sos_assumption_2(config, gain, radius)
        k = sos["P_scale_needed"]
        verdicts = [
            _sos_with_scaled_P(config, gain, radius, factor * k)
            for factor in (0.99, 1.01)
        ] if np.isfinite(k) else ["-", "-"]  # fmt: skip
        a2_rows.append(
            [_g(gain), _g(radius), a2.samples, f"{100 * a2.fraction_holding:.0f} %",
             _g(a2.worst_margin), _g(a2.P_scale_needed)]
        )  # fmt: skip
        sos_rows.append(
            [_g(gain), sos["solver"], "feasible" if sos["feasible"] else "infeasible",
             _g(sos["min_eig"]), _g(k), *verdicts]
        )  # fmt: skip
        findings.setdefault("assumption2", []).append((a2, sos))
    text = [
        SECTION_TITLES[3],
        "",
        "### Plant + cascaded PID at hover (Drake `Linearize`)",
        "",
        f"Iris parameters, zero velocity command, equilibrium residual "
        f"|xdot| = {hover.residual:.1e}. The {len(POSITION_AND_YAW)} states "
        f"x, y, z, yaw are pure integrators under velocity control "
        f"(eigenvalues 0, as expected); the other "
        f"{hover.reduced_eigenvalues.size}:",
        "",
        _table(["eigenvalue", "|lambda| [1/s]", "damping ratio"], eig_rows),
        "",
        f"{'Stable' if hover.stable else 'NOT stable'}: all of them in the "
        f"open left half plane; slowest {_g(-hover.reduced_eigenvalues.real.max())}"
        f" /s, least damping {_g(hover.damping.min(), 3)}.",
        "",
        "Mass and inertia of the flown vehicle off the PID's model:",
        "",
        _table(["m, I scale", "stable", "max Re", "least damping"], robust_rows),
        "",
        "The plant's linear model at hover with mass m and principal "
        "inertias Ixx, Iyy, Izz as symbols (`ToSymbolic`, symbolic numeric "
        "parameters, symbolic Jacobian; state order x, y, z, roll, pitch, "
        "yaw, then rates; nonzero entries):",
        "",
        "    " + "\n    ".join(entries),
        "",
        "### J* as an ISS Lyapunov function (Lemma 5, m = 0)",
        "",
        f"{iss_paper.steps} consecutive successful solves: J* decreased on "
        f"{100 * iss_paper.fraction_decreasing:.0f} % of the steps; largest "
        f"increase {_g(iss_paper.largest_increase)}. Lemma 5's bound "
        f"L_z0 e(k|k-1) - F_lower(x~_(k-1)) with L_z0 = "
        f"{_g(iss_paper.L_z0)} (paper's L_f and L_F, L_E = {_g(L_E)}) was "
        f"exceeded {iss_paper.violations} times; the largest Delta J* / "
        f"bound where the bound is positive is "
        f"{_g(iss_paper.largest_bound_use)}: the bound is valid here but "
        f"vacuous (L_f^(n-1) makes it huge).",
        "",
        "### Assumption 2 with the IBVS law h = -lambda g_free^+ e, E = e'Pe",
        "",
        "Sampled on the model (Euler step, exact g, full F with both "
        "barriers), polygons near the desired one with |e| <= eps_0 (eps_0: "
        "half the radius keeping h within the input limits):",
        "",
        _table(
            [
                "lambda [1/s]",
                "eps_0",
                "samples",
                "E(f)-E <= -F holds",
                "worst margin",
                "P scale needed",
            ],
            a2_rows,
        ),  # fmt: skip
        "",
        "Sum of squares on the polynomial surrogate (g frozen at the desired "
        "polygon, B_x = 0 on the plateau, B_nu replaced by its quadratic "
        "upper bound on the ball). The surrogate's condition is a "
        "homogeneous quadratic form in e, so the SOS program is an LMI; k is "
        "the exact smallest scale of P for which it passes:",
        "",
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
        ),  # fmt: skip
        "",
        f"Whenever P <= Q (here: {'yes' if p_below_q else 'no'}), Assumption "
        "2 cannot hold for any local controller: E(f) >= 0 gives E(f) - E >= "
        "-e'Pe >= -e'Qe, while F >= e'Qe + nu'R nu, so E(f) - E + F >= "
        "nu'R nu >= 0, with equality only for nu = 0, which leaves e "
        "unchanged. For the IBVS h the samples need P scaled by the 'P scale "
        "needed' above, the surrogate by k (its worst direction is the "
        "component whose error is cheap in Q and P but whose correcting "
        "input is expensive in R: with the defaults, the log-area, "
        "q_3 = p_3 = 1 against r_vz = 300).",
    ]
    return "\n".join(text)


def _summary(findings) -> str:
    """One line per finding, with its figure."""
    lines = ["## Summary", ""]
    bad = ", ".join(findings["g_paper_disagreeing_entries"])
    lines.append(
        f"- g: symbolic derivation = closed form for every entry "
        f"({'yes' if findings['g_closed_form_exact'] else 'NO'}); printed "
        f"entries wrong: {bad}; printed/exact = 18 A to "
        f"{findings['g_row3_ratio_relative_error']:.0e}."
    )
    for name, res in findings["L_f_verdicts"]:
        lines.append(
            f"- Lemma 2, {name}: paper L_f {_g(res.paper)}, true in "
            f"[{_g(res.lower)}, {_g(res.upper)}]: {res.verdict().split(':')[0]}."
        )
    for name, res in findings["L_F_verdicts"]:
        lines.append(
            f"- Lemma 3, {name}: paper L_F {_g(res.paper)}, true in "
            f"[{_g(res.lower)}, {_g(res.upper)}]: {res.verdict().split(':')[0]}."
        )
    lines.append(
        f"- Lemma 4 as printed: min F - c|x~|^2 = "
        f"{_g(findings['lemma4_paper_margin'])} (fails at x~_des); error form: "
        f"min {_g(findings['lemma4_error_margin'])} (holds)."
    )
    lines.append(
        f"- Lemma 1: {'holds' if findings['lemma1_holds_paper'] else 'FAILS'}; "
        f"measured e(k+n|k) is {_g(findings['lemma1_ratio_at_n'])} of the bound."
    )
    f = findings["feasibility"]
    lines.append(
        f"- Feasibility bound: xi_max = {_g(f.xi_max_paper)} (paper L_f), "
        f"<= {_g(f.xi_max_lower)} (true L_f); measured xi {_g(f.xi_measured)}: "
        f"{'satisfied' if f.satisfied_paper else 'violated'}, yet the loops ran."
    )
    hover = findings["hover"]
    lines.append(
        f"- Plant + PID at hover: {'stable' if hover.stable else 'NOT stable'}, "
        f"slowest pole {_g(hover.reduced_eigenvalues.real.max())} /s, least "
        f"damping {_g(hover.damping.min(), 3)}."
    )
    iss = findings["iss"]
    lines.append(
        f"- J* (Lemma 5): decreased on {100 * iss.fraction_decreasing:.0f} % of "
        f"{iss.steps} steps, largest increase {_g(iss.largest_increase)}; "
        f"bound exceeded {iss.violations} times (L_z0 = {_g(iss.L_z0)}: vacuous)."
    )
    for a2, sos in findings["assumption2"]:
        lines.append(
            f"- Assumption 2, IBVS lambda = {_g(a2.gain)}: holds on "
            f"{100 * a2.fraction_holding:.0f} % of samples"
            f"{' (P <= Q: no h can work)' if findings['P_below_Q'] else ''}; "
            f"SOS on the surrogate passes iff P is scaled by >= "
            f"{_g(sos['P_scale_needed'])} "
            f"(exact k of the LMI)."
        )
    return "\n".join(lines)


def build_report(
    config: VerificationConfig | None = None, options: ReportOptions | None = None
):
    """Runs every check and returns ``(markdown, findings)``.

    Parameters
    ----------
    config : VerificationConfig
        The NMPC configuration and scene (default: the NMPC's defaults).
    options : ReportOptions
        Sizes of the studies (default: the full study).
    """
    config = VerificationConfig() if config is None else config
    options = ReportOptions() if options is None else options
    findings: dict = {}
    timings = {}
    start = time.perf_counter()
    sections = [_section_symbolic(options, findings)]
    timings["symbolic"] = time.perf_counter() - start
    sections.append(_section_lipschitz(config, options, findings))
    timings["lipschitz"] = time.perf_counter() - start - sum(timings.values())
    records = _closed_loops(config, options)
    sections.append(_section_disturbance(config, options, records, findings))
    timings["closed loops"] = time.perf_counter() - start - sum(timings.values())
    sections.append(_section_stability(config, options, records, findings))
    timings["stability"] = time.perf_counter() - start - sum(timings.values())
    header = [
        "# Verification of the paper's claims",
        "",
        f"Configuration: the NMPC's `MpcConfig` (horizon {config.horizon}, "
        f"dt {config.dt} s, Q {config.Q.tolist()}, R {list(config.mpc.R)}, "
        f"P {config.P.tolist()}, dof {config.mpc.dof}), depth "
        f"{config.depth} m, desired polygon: regular {config.vertex_count}-gon "
        f"of radius {config.desired_radius}. Seed {options.seed}.",
        "",
        "Time per section: "
        + ", ".join(f"{k} {v:.1f} s" for k, v in timings.items())
        + ".",
    ]
    sections.insert(0, _summary(findings))
    return "\n\n".join(["\n".join(header)] + sections) + "\n", findings
