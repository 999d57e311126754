"""The image-moment NMPC's compiled horizon (model/fast_moments.py,
``MpcConfig.evaluation = "compiled"``) against its vectorised numpy form
in control/moments_nmpc.py, written separately: the cost, the predicted
features, the gradient and the Gauss-Newton Hessian agree to rounding in
every form of the OCP; the plans the numpy form marks as undefined are
undefined alike; a control step gives the same twist; and the features'
compiled simplicity test answers as the generic one. Both forms' gradients
are their costs' by central differences in tests/test_moments_nmpc.py."""

import dataclasses

import numpy as np
import pytest
from conftest import TEST_Q, TEST_R4, rectangle

from control.config import MpcConfig
from control.moments_nmpc import MomentGoal, MomentsNmpc
from model.fast_polygon import fast_is_simple_polygon
from model.polygon import is_simple_polygon

GOAL = MomentGoal.FromView(rectangle([0.05, -0.04], 0.3, 0.18, 0.15), 2.0)

# Each a form of the OCP: MpcConfig fields, and the data's options.
FORMS = {
    "paper's cost": ({}, {}),
    "change penalty": ({"R_delta": [3.0, 2.0, 5.0, 1.0]}, {"previous": True}),
    "change penalty from rest": ({"R_delta": [1.0, 1.0, 2.0, 1.0]}, {}),
    "per unit time": ({"weighting": "per_time", "horizon": 12}, {"previous": True}),
    "relaxed": ({}, {"relaxed": True}),
    # The centroid within the field of view's margin (x bound 1.43, margin
    # 0.4) and the area within its lower bound's (0.05, margin 0.1): the
    # barriers' curvature in the Gauss-Newton Hessian.
    "near the barriers": ({}, {"center": (1.2, 0.7), "half": (0.14, 0.12)}),
}


def _ocps(fields):
    config = MpcConfig(solver="rti", Q=TEST_Q, P=TEST_Q, R=TEST_R4, **fields)
    return [
        MomentsNmpc(dataclasses.replace(config, evaluation=evaluation), GOAL).ocp
        for evaluation in ("numpy", "compiled")
    ]


def _case(rng, ocps, options, plan_scale=0.1):
    center = options.get("center", rng.uniform([-0.5, -0.4], [0.5, 0.4]))
    half = options.get("half", rng.uniform([0.1, 0.08], [0.4, 0.3]))
    vertices = rectangle(center, *half, rng.uniform(-0.8, 0.8))
    previous = rng.uniform(-0.2, 0.2, 4) if options.get("previous") else None
    datas = []
    for ocp in ocps:
        data = ocp.make_data(vertices)
        data.previous_twist = previous
        data.relaxed = options.get("relaxed", False)
        datas.append(data)
    U = rng.uniform(-plan_scale, plan_scale, (ocps[0].horizon, 4))
    return datas, U


def _both(method, ocps, datas, U):
    """``method`` of the numpy and the compiled OCP, each on its data."""
    return [getattr(o, method)(U, d) for o, d in zip(ocps, datas, strict=True)]


def _relative(value, reference):
    return np.max(np.abs(value - reference)) / max(np.max(np.abs(reference)), 1e-300)


@pytest.mark.parametrize("form", FORMS)
def test_compiled_horizon_agrees_with_numpy(rng, form):
    fields, options = FORMS[form]
    ocps = _ocps(fields)
    curved = 0
    for _ in range(12):
        datas, U = _case(rng, ocps, options)
        (J_np, x_np), (J_c, x_c) = _both("evaluate", ocps, datas, U)
        assert np.isfinite(J_np) and J_c == pytest.approx(J_np, rel=1e-13)
        np.testing.assert_allclose(x_c, x_np, rtol=0, atol=1e-14)
        (_, g_np), (_, g_c) = _both("cost_and_gradient", ocps, datas, U)
        assert _relative(g_c, g_np) < 1e-12
        (Jn, gn, Hn), (Jc, gc, Hc) = _both("gauss_newton", ocps, datas, U)
        assert Jc == pytest.approx(Jn, rel=1e-13)
        assert _relative(gc, gn) < 1e-12 and _relative(Hc, Hn) < 1e-12
        np.testing.assert_array_equal(Hc, Hc.T)
        # The barriers' curvature: the Hessian above its quadratic terms'.
        plain = ocps[0].gauss_newton(U, dataclasses.replace(datas[0], relaxed=True))
        curved += not np.allclose(Hn, plain[2], rtol=1e-9, atol=0)
    if form == "near the barriers":
        assert curved == 12


@pytest.mark.parametrize(
    "case", ["past a limit", "across the area's bound", "across the view's edge"]
)
def test_undefined_plans_are_undefined_alike(rng, case):
    ocps = _ocps({})
    # The centroid at x 1.35 (the bound 1.43), the area 0.053 (the bound 0.05).
    start = {"center": (1.35, 0.0), "half": (0.12, 0.11)}
    datas, U = _case(rng, ocps, start, plan_scale=0.01)
    assert all(np.isfinite(ocp.cost(U, d)) for ocp, d in zip(ocps, datas, strict=True))
    if case == "past a limit":
        U[3, 2] = 1.01 * ocps[0].nu_max[2]
    elif case == "across the area's bound":
        U[:, 2] = -0.9 * ocps[0].nu_max[2]  # a_n grows: the region shrinks
    else:
        U[:, 0] = -0.9 * ocps[0].nu_max[0]  # the centroid moves out at +x
    for ocp, data in zip(ocps, datas, strict=True):
        J, x_traj = ocp.evaluate(U, data)
        assert J == np.inf and x_traj is None
        J, gradient = ocp.cost_and_gradient(U, data)
        assert J == np.inf and not gradient.any()


def test_a_control_step_gives_the_numpy_form_s_twist():
    vertices = rectangle((0.3, -0.2), 0.22, 0.14, 0.3)
    twists = []
    for evaluation in ("numpy", "compiled"):
        config = MpcConfig(
            solver="rti", Q=TEST_Q, P=TEST_Q, R=TEST_R4, evaluation=evaluation
        )
        mpc = MomentsNmpc(config, GOAL)
        for _ in range(3):  # warm-started steps
            nu, stats = mpc.solve(vertices, 2.0)
            assert stats.success, stats.solver_status
        twists.append(nu)
    np.testing.assert_allclose(twists[1], twists[0], rtol=0, atol=1e-10)


def test_fast_simplicity_test_is_the_generic_one(rng):
    # Random star polygons, bow ties, vertices on a grid (collinear edges
    # and touching vertices) and a repeated vertex.
    cases = [
        np.array([[0, 0], [1, 1], [1, 0], [0, 1]], float),
        np.array([[0, 0], [1, 0], [2, 0], [2, 1], [0, 1]], float),
        np.array([[0, 0], [2, 0], [1, 0], [1, 1]], float),
        np.array([[0, 0], [1, 0], [1, 0], [1, 1], [0, 1]], float),
    ]
    for _ in range(200):
        count = rng.integers(3, 12)
        if rng.random() < 0.5:
            angles = np.sort(rng.uniform(0, 2 * np.pi, count))
            radii = rng.uniform(0.2, 1.0, count)
            points = np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
        else:
            points = rng.integers(0, 4, (count, 2)).astype(float)
        cases.append(points)
    simple = 0
    for points in cases:
        expected = is_simple_polygon(points)
        assert fast_is_simple_polygon(points) == expected, points
        simple += expected
    assert 0 < simple < len(cases)
