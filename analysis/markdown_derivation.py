"""Sections 1 and 2 of the verification report: the symbolic derivation
of g and the Lipschitz constants (Lemmas 2, 3, 4).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from analysis.markdown_blocks import (
    SECTION_TITLES,
    blocks,
    number,
    paragraph,
    shortened,
    table,
)

if TYPE_CHECKING:
    from analysis.report import VerificationReport

__all__ = [
    "DERIVED_G34_FILE",
    "section_lipschitz",
    "section_symbolic",
]

# The side file of the derived g_34.
DERIVED_G34_FILE = "derived_g34_N3.txt"


# ------------------------------------------------------------ section 1


def section_symbolic(report: VerificationReport) -> str:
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
            number(r.signed_area),
            number(r.ratio_g34, 8),
            number(r.ratio_g35, 8),
            number(r.eighteen_area, 8),
        ]
        for r in g.ratios
    ]
    return blocks(
        SECTION_TITLES[0],
        paragraph(
            "g = (dx~/ds) L(s, Z) derived with `pydrake.symbolic` from symbolic "
            "vertices (vertex mean, shoelace area, angle terms of `model.polygon`) "
            "and compared *exactly* (numerators of rational functions) with the "
            "closed form `feature_interaction_matrix` and with the matrix as "
            "printed (`paper_feature_interaction_matrix`)."
        ),
        table(
            [
                "N",
                "entries = closed form",
                "entries = printed",
                "printed entries that are wrong",
            ],
            rows,
        ),
        paragraph(
            "Row 3 (log-area), exact: `g_34 = 3 y_c = (1/(2A)) sum (y_j + y_{j+1}) "
            "d_j`, `g_35 = -3 x_c`, with the signed area A and the *area* "
            "centroid; printed: `g_34 = 9 sum (y_j + y_{j+1}) d_j`, `g_35 = -9 "
            "sum (x_j + x_{j+1}) d_j`. The derived g_34 for N = 3, as "
            f"`pydrake.symbolic` gives it ({len(g.derived_g34)} characters; "
            f"in full in `{DERIVED_G34_FILE}`), begins:"
        ),
        f"    {shortened(g.derived_g34)}",
        "Printed / exact on random quadrilaterals (the ratio should be 18 A):",
        table(["signed area A", "g_34 ratio", "g_35 ratio", "18 A"], ratio_rows),
        f"Largest relative gap between the ratio and 18 A: "
        f"{g.row3_ratio_relative_error:.1e}.",
    )


# ------------------------------------------------------------ section 2


def section_lipschitz(report: VerificationReport) -> str:
    config, lemma2, lemma3 = report.config, report.lemma2, report.lemma3
    lemma2_rows = []
    for row in lemma2.rows:
        b, E1 = row.bounds, row.angle_denominator
        lemma2_rows.append(
            [
                row.box.name,
                f"[{number(row.area.lo)}, {number(row.area.hi)}]",
                f"[{number(E1[0])}, {number(E1[1])}]",
                number(b.paper),
                number(b.lower),
                number(b.upper),
                b.leaves,
                b.verdict(),
            ]
        )
    lemma3_rows = [
        [
            b.name,
            number(b.paper),
            number(b.lower),
            number(b.upper),
            b.leaves,
            b.verdict(),
        ]
        for b in lemma3.rows
    ]
    lemma4_rows = [
        [
            row.name,
            number(row.c),
            number(row.paper_margin),
            np.array2string(row.paper_argmin, precision=3),
            number(row.error_margin),
        ]
        for row in report.lemma4.rows
    ]
    return blocks(
        SECTION_TITLES[1],
        "### Lemma 2: L_f of the nominal discrete map [s, x~] -> f",
        paragraph(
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
        table(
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
        paragraph(
            "The paper's L_f depends only on nu_z, w_z, z and dt; the true "
            "constant grows without bound as the area or E1 shrinks (the last "
            "rows), so no finite L_f holds on the whole constraint set unless "
            "|E1| and the area are bounded away from zero. On any box it is at "
            "least 1 (the x~ block of the Jacobian is the identity)."
        ),
        "### Lemma 3: L_F of the stage cost in x~",
        paragraph(
            "F = e'Qe + nu'R nu + B_x + B_nu; its gradient in x~ is 2Qe + "
            "grad B_x. The paper's L_F = 2 |x~| sigma_max(Q) with |x~| taken "
            "as the largest magnitude of each component over the box. Upper "
            "bound: intervals on 2Qe and on the barrier slope |L'|/L^2 (on a "
            "fine partition of rho), branch and bound."
        ),
        table(
            ["x~ box", "paper L_F", "lower", "certified upper", "sub-boxes", "verdict"],
            lemma3_rows,
        ),
        "### Lemma 4: F >= min(q, r) |x~|^2",
        paragraph(
            "Smallest F - c|x~|^2 (as printed) and F - c|x~ - x~_des|^2 (error "
            "form) over the samples (x~_des included):"
        ),
        table(
            ["x~ box", "c", "min F - c|x~|^2", "at x~", "min F - c|e|^2"],
            lemma4_rows,
        ),
        paragraph(
            "As printed, Lemma 4 fails wherever x~_des != 0: at x~ = x~_des, "
            "nu = 0 the cost is 0 while c|x~_des|^2 > 0. In the error form it "
            "holds: F - c|e|^2 = e'(Q - cI)e + nu'R nu + B_x + B_nu >= 0, since "
            "B_nu >= 0 and B_x >= 0 when x~_des lies on the barriers' plateau "
            "(then B_x = b_1 + b_2 - 2 >= 0)."
        ),
    )
