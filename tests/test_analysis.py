"""Pins the verification findings of ``analysis/``.

- the symbolic derivation of g agrees with the closed form for N = 3..8,
  and the paper's printed row 3 disagrees (by the factor 18 A);
- the interval type encloses every sampled value, and the certified upper
  bounds are at least the sampled lower bounds on every box tried;
- plant + PID linearised at hover is stable;
- the SOS program brackets the P scale Assumption 2 needs;
- the typed report renders with its configuration, glossary and sections;
- ``examples/verify_model.py --quick`` runs end to end, on the defaults and
  on a scenario file.
"""

import dataclasses

import numpy as np
import pytest
from conftest import load_example
from pydrake.symbolic import Variable

from analysis.config import VerificationConfig
from analysis.disturbance import feasibility_xi_bound, lemma1_bound
from analysis.evaluate import evaluate_matrix
from analysis.hover import (
    POSITION_AND_YAW,
    hover_linearization,
    parametric_plant_linearization,
)
from analysis.interval import Interval
from analysis.lipschitz import discrete_map_lipschitz, paper_L_f, vertex_boxes
from analysis.markdown import DERIVED_G34_FILE, GLOSSARY, render_markdown, side_files
from analysis.report import SECTION_TITLES, ReportOptions, run_verification
from analysis.stability import sos_assumption_2
from analysis.stage_cost_bounds import (
    check_stage_cost_lower_bound,
    stage_cost_lipschitz,
    state_boxes,
)
from analysis.symbolic_g import compare_g, exactly_equal, row3_ratio_on_samples
from diagrams.scenarios import COASTLINE_WINDOW_INSET
from systems.quadrotor_plant import QuadrotorParams


@pytest.mark.parametrize("N", range(3, 9))
def test_symbolic_g_agrees_with_closed_form_and_not_with_printed_row3(N):
    comparison = compare_g(N)
    assert comparison.agrees_with_exact.all()
    wrong = {tuple(ij) for ij in np.argwhere(~comparison.agrees_with_paper)}
    assert wrong == {(2, 3), (2, 4)}


def test_printed_row3_is_18_area_times_the_exact_one():
    for row in row3_ratio_on_samples(5, count=6, seed=3):
        assert row.ratio_g34 == pytest.approx(row.eighteen_area, rel=1e-9)
        assert row.ratio_g35 == pytest.approx(row.eighteen_area, rel=1e-9)


def test_exact_comparison_detects_a_small_difference():
    x, y = Variable("x"), Variable("y")
    assert exactly_equal((x + y) / (x * y), 1 / x + 1 / y)
    assert not exactly_equal((x + y) / (x * y), 1 / x + 1 / y + 1e-6 * x)


def test_interval_operations_enclose_sampled_values():
    rng = np.random.default_rng(1)
    lo = rng.uniform(-2, 2, 200)
    a = Interval(lo, lo + rng.uniform(0, 1, 200))
    lo = rng.uniform(0.1, 2, 200)
    b = Interval(lo, lo + rng.uniform(0, 1, 200))
    operations = [
        (lambda p, q: p * q - q, lambda p, q: p * q - q),
        (lambda p, q: p / q + p**2, lambda p, q: p / q + p**2),
        (lambda p, q: (p * q).exp() * q.log(), lambda p, q: np.exp(p * q) * np.log(q)),
        (lambda p, q: abs(p) ** 3 / q**-2, lambda p, q: np.abs(p) ** 3 * q**2),
    ]
    for on_intervals, on_points in operations:
        bound = on_intervals(a, b)
        for t in np.linspace(0.0, 1.0, 7):
            p = a.lo + t * (a.hi - a.lo)
            q = b.hi - t * (b.hi - b.lo)
            value = on_points(p, q)
            assert np.all(bound.lo <= value) and np.all(value <= bound.hi)


def test_interval_division_by_zero_straddling_interval_is_unbounded():
    result = Interval(1.0, 2.0) / Interval(-1.0, 1.0)
    assert result.lo == -np.inf and result.hi == np.inf


def test_compiled_evaluation_matches_drake():
    x, y = Variable("x"), Variable("y")
    M = np.array([[x * y + x / y, (x - y) ** 3], [np.log(x) * y, 2.0 + 0 * x]])
    values = evaluate_matrix(M, {x: np.array([0.5, 2.0]), y: np.array([3.0, -1.5])})
    for k, (xv, yv) in enumerate([(0.5, 3.0), (2.0, -1.5)]):
        for i in range(2):
            for j in range(2):
                expected = M[i, j].Evaluate({x: xv, y: yv})
                got = np.broadcast_to(values[i][j], (2,))[k]
                assert got == pytest.approx(expected)


def test_lemma2_certified_upper_bound_exceeds_sampled_lower_bound_on_every_box():
    config = VerificationConfig()
    for k, box in enumerate(vertex_boxes(config)):
        result = discrete_map_lipschitz(box, samples=5000, seed=k, max_leaves=16)
        assert 1.0 <= result.lower <= result.upper, box.name
        assert result.paper == pytest.approx(paper_L_f(1.0, 0.5, 10.0, 0.05))


def test_lemma2_fails_near_the_angle_singularity():
    config = VerificationConfig()
    singular = vertex_boxes(config)[-1]
    result = discrete_map_lipschitz(singular, samples=5000, seed=0, max_leaves=16)
    assert result.lower > 10 * result.paper


def test_lemma3_bounds_bracket_and_lemma4_fails_as_printed():
    config = VerificationConfig()
    for k, box in enumerate(state_boxes(config)):
        result = stage_cost_lipschitz(box, config, samples=5000, seed=k, max_leaves=64)
        assert result.lower <= result.upper, box.name
    plateau = state_boxes(config)[0]
    lemma4 = check_stage_cost_lower_bound(plateau, config, samples=2000)
    assert lemma4.paper_margin < 0.0  # F(x_des, 0) = 0 < c |x_des|^2
    assert lemma4.error_margin >= 0.0


def test_hover_linearization_of_plant_and_pid_is_stable():
    hover = hover_linearization()
    assert hover.residual < 1e-6
    assert hover.stable
    assert np.sum(np.abs(hover.eigenvalues) < 1e-9) == len(POSITION_AND_YAW)


def test_parametric_plant_linearization_has_the_symbols():
    A, B, (m, Ixx, Iyy, Izz) = parametric_plant_linearization()
    params = QuadrotorParams.iris()
    env = {m: 2.0, Ixx: 0.03, Iyy: 0.04, Izz: 0.05}
    assert B[8, 0].Evaluate(env) == pytest.approx(0.5)
    assert B[9, 1].Evaluate(env) == pytest.approx(params.arm_length / 0.03)
    assert A[6, 4].Evaluate(env) == pytest.approx(params.gravity)


def test_sos_program_brackets_the_P_scale_assumption_2_needs():
    config = VerificationConfig()
    result = sos_assumption_2(config, gain=1.0, eps0=0.05)
    assert not result.feasible  # P = Q cannot satisfy Assumption 2
    k = result.P_scale_needed
    verdicts = []
    for factor in (0.99, 1.01):
        scaled = dataclasses.replace(
            config, mpc=dataclasses.replace(config.mpc, P=tuple(config.P * k * factor))
        )
        verdicts.append(sos_assumption_2(scaled, 1.0, 0.05).feasible)
    assert verdicts == [False, True]


def test_disturbance_bounds_formulas():
    np.testing.assert_allclose(lemma1_bound(2.0, 1.0, 3), [0.0, 1.0, 3.0, 7.0])
    bound = feasibility_xi_bound(1.0, horizon=3, eps0=0.1, P=[2.0, 1.0])
    # a_eps = 0.02, a_eps_f = 0.01, L_E = 0.4; m = 2 binds: 0.01 / (0.4 * 3).
    assert bound["xi_max"] == pytest.approx(0.01 / 1.2)
    assert bound["binding_m"] == 2


@pytest.fixture(scope="module")
def small_report():
    # The quick options (one run, RTI, one IBVS gain), smaller still.
    options = dataclasses.replace(
        ReportOptions.quick(),
        vertex_counts=(3,),
        lipschitz_samples=2000,
        lipschitz_leaves=8,
        stage_cost_leaves=8,
        closed_loop_steps=5,
        assumption2_samples=50,
    )
    return run_verification(VerificationConfig(), options)


def test_rendered_report_opens_with_its_configuration_and_glossary(small_report):
    text = render_markdown(small_report)
    lines = text.splitlines()
    assert lines[0] == "# Verification of the paper's claims"
    assert f"Configuration checked: {VerificationConfig().name}." in lines[:5]
    positions = [text.index(t) for t in ("## Glossary", "## Summary", *SECTION_TITLES)]
    assert positions == sorted(positions)
    glossary = text.split("## Glossary")[1].split("## Summary")[0]
    for symbol, _ in GLOSSARY:
        assert f"- `{symbol}`: " in glossary
    named = {name for symbol, _ in GLOSSARY for name in symbol.split(", ")}
    for symbol in ("E1", "rho", "xi", "a_eps", "L_z0", "L_f", "L_F", "sigma_max(.)"):
        assert symbol in named
    assert max(len(line) for line in lines) <= 200
    assert not any(line.startswith(">") for line in lines)


def test_long_expressions_go_to_side_files(small_report):
    text = render_markdown(small_report)
    derived = small_report.g_derivation.derived_g34
    assert len(derived) > 200 and derived not in text
    assert DERIVED_G34_FILE in text
    assert side_files(small_report)[DERIVED_G34_FILE] == derived + "\n"


def test_typed_report_gives_the_headline_figures(small_report):
    figures = small_report.headline_figures()
    assert figures["g_closed_form_exact"]
    assert figures["g_paper_disagreeing_entries"] == ["g_34", "g_35"]
    assert figures["L_f_paper"] == pytest.approx(paper_L_f(1.0, 0.5, 10.0, 0.05))
    assert len(figures["L_f_verdicts"]) == len(vertex_boxes(VerificationConfig()))
    for lower, upper in figures["L_f_brackets"] + figures["L_F_brackets"]:
        assert lower <= upper
    assert figures["lemma4_paper_margin"] < 0.0 <= figures["lemma4_error_margin"]
    assert figures["hover_stable"] and figures["P_below_Q"]


def test_verify_model_quick_runs_end_to_end(tmp_path, capsys):
    load_example("verify_model").main(["--quick", "--output-dir", str(tmp_path)])
    report = (tmp_path / "verification_report.md").read_text()
    assert "Configuration checked: the NMPC's MpcConfig defaults." in report
    for title in SECTION_TITLES:
        assert title in report
    for heading in (
        "Lemma 1",
        "Lemma 2",
        "Lemma 3",
        "Lemma 4",
        "Lemma 5",
        "Assumption 2",
        "Feasibility bound",
    ):
        assert heading in report
    assert "## 1." in capsys.readouterr().out


def test_verify_model_checks_the_scenario_it_is_given(tmp_path):
    scenario = tmp_path / "coast.yaml"
    scenario.write_text(
        "altitude: 12.0\nmpc:\n  horizon: 8\ncamera:\n  intrinsics:\n    fx: 300.0\n"
    )
    output = tmp_path / "out"
    load_example("verify_model").main(
        ["--quick", "--scenario", str(scenario), "--output-dir", str(output)]
    )
    report = (output / "verification_report.md").read_text()
    opening = " ".join(report.split("## Glossary")[0].split())
    assert f"Configuration checked: the coastline scenario {scenario}." in opening
    assert "horizon 8" in opening and "Depth 12.0 m" in opening
    # The level window: 360 px / 300 px, less the coastline's inset.
    half_width = round(360.0 / 300.0 - COASTLINE_WINDOW_INSET[0], 6)
    assert f"field of view [{-half_width:g}, {half_width:g}," in opening
    rows = [line.split(" | ")[0] for line in report.splitlines()]
    assert "| 8" in rows and "| 9" not in rows  # Lemma 1's rows: i = 1 .. n = 8
    assert (output / DERIVED_G34_FILE).is_file()
