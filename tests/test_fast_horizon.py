"""The NMPC's compiled horizon (``MpcConfig.evaluation = "compiled"``,
model/fast_horizon.py) against the vectorised numpy evaluation it
replaces, which was written separately from it: the cost, the states, the
partial derivatives, the states' Jacobian and the Gauss-Newton model agree
to rounding in every form of the OCP the kernels take; the cases the
numpy path marks as undefined (a degenerate polygon, a plan past its
limits, a crossed barrier) are undefined alike; and the Jacobian is that
of the compiled states by central differences."""

import dataclasses

import numpy as np
import pytest
from conftest import TEST_Q, TEST_R4, random_polygon

from control.config import MpcConfig
from control.ocp import VisualServoOcp
from model.barriers import StateBarrierParams, state_barrier_curvature
from model.polygon import polygon_state

N = 6
HORIZON = 7

# Each a form of the OCP: MpcConfig fields, and the data's options.
FORMS = {
    "paper's cost": ({}, {}),
    "coastline's": (
        {
            "angle_error": "angle",
            "weighting": "per_time",
            "actuation_time_constant": 0.5,
            "twist_reference": "target_motion",
        },
        {"mapped": True, "drift": True, "feed_forward": True, "measured": True},
    ),
    "six dof": ({"dof": 6}, {"drift": True}),
    "six dof, mapped, lag from the last twist": (
        {"dof": 6, "actuation_time_constant": 0.3},
        {"mapped": True, "previous": True},
    ),
    "change penalty": ({"R_delta": [3.0, 2.0, 5.0, 1.0]}, {"previous": True}),
    "relaxed": ({"angle_error": "angle"}, {"relaxed": True, "mapped": True}),
    # The centroid within the field of view's margin, the area within its
    # bound's: the barriers' curvature in the Gauss-Newton Hessian.
    "near the barriers": (
        {"angle_error": "angle"},
        {"center": (1.1, 0.0), "scale": 0.3, "drift": True, "plan_scale": 0.1},
    ),
}


def _ocp_pair(rng, fields, options):
    dof = fields.get("dof", 4)
    R = TEST_R4 if dof == 4 else (5.0, 10.0, 30.0, 20.0, 20.0, 5.0)
    config = MpcConfig(horizon=HORIZON, Q=TEST_Q, P=TEST_Q, R=R, **fields)
    barrier = StateBarrierParams()
    ocps = [
        VisualServoOcp(dataclasses.replace(config, evaluation=evaluation), barrier)
        for evaluation in ("numpy", "compiled")
    ]
    scale, center = options.get("scale", 0.4), options.get("center", (0.05, -0.03))
    s = random_polygon(rng, N, scale=scale, center=center)
    x_desired = polygon_state(random_polygon(rng, N, scale=0.4))
    ds_dt = rng.normal(0.0, 0.05, (N, 2)) if options.get("drift") else None
    K = None
    if options.get("mapped"):
        K = np.eye(2 * N) + rng.normal(0.0, 0.05, (2 * N, 2 * N))
    data = []
    for ocp in ocps:
        d = ocp.make_data(s, 2.0, x_desired, ds_dt, motion_map=K)
        d.state = polygon_state(s)
        d.relaxed = bool(options.get("relaxed"))
        if options.get("feed_forward"):
            d.feed_forward = np.array([0.4, 0.0, 0.0, 0.0, 0.0, 0.0])
        if options.get("measured"):
            d.measured_twist = np.full(dof, 0.1)
        if options.get("previous"):
            d.previous_twist = np.full(dof, -0.05)
        data.append(d)
    return ocps, data


def _plans(rng, ocp, count=3, scale=0.4):
    return [
        rng.uniform(-scale, scale, (HORIZON, ocp.dof)) * ocp.nu_max
        for _ in range(count)
    ]


@pytest.mark.parametrize("form", FORMS)
def test_compiled_evaluations_are_numpys_to_rounding(rng, form):
    fields, options = FORMS[form]
    (numpy_ocp, compiled_ocp), (numpy_data, compiled_data) = _ocp_pair(
        rng, fields, options
    )
    plans = np.stack(_plans(rng, numpy_ocp, scale=options.get("plan_scale", 0.4)))
    expected = numpy_ocp._rollouts_and_terms(plans, numpy_data)
    got = compiled_ocp._rollouts_and_terms(plans, compiled_data)
    finite = 0
    for e, g in zip(expected, got, strict=True):
        assert g.error == e.error == ""
        if not np.isfinite(e.J):
            assert g.J == np.inf
            continue
        finite += 1
        np.testing.assert_allclose(g.J, e.J, rtol=1e-12)
        for field in ("x_traj", "s_traj", "nus", "dJ_dx", "dJ_dU"):
            scale = np.abs(getattr(e, field)).max()
            np.testing.assert_allclose(
                getattr(g, field), getattr(e, field), rtol=0, atol=1e-11 * scale
            )
        if e.angle_slope is None:
            assert g.angle_slope is None
        else:
            np.testing.assert_allclose(g.angle_slope, e.angle_slope, rtol=1e-12)
        Jx_numpy = numpy_ocp._state_jacobian(e, numpy_data)
        Jx = compiled_ocp._state_jacobian(g, compiled_data)
        np.testing.assert_allclose(
            Jx, Jx_numpy, rtol=0, atol=1e-11 * abs(Jx_numpy).max()
        )
    assert finite >= 2


@pytest.mark.parametrize("form", FORMS)
def test_compiled_gauss_newton_model_is_numpys(rng, form):
    fields, options = FORMS[form]
    (numpy_ocp, compiled_ocp), (numpy_data, compiled_data) = _ocp_pair(
        rng, fields, options
    )
    U = _plans(rng, numpy_ocp, 1, options.get("plan_scale", 0.2))[0]
    J, gradient, H = numpy_ocp.gauss_newton(U, numpy_data)
    J_c, gradient_c, H_c = compiled_ocp.gauss_newton(U, compiled_data)
    assert np.isfinite(J)
    if form == "near the barriers":
        x_traj = numpy_ocp._evaluation(U, numpy_data).x_traj
        curvature = state_barrier_curvature(x_traj[:-1], numpy_ocp.barrier)
        assert curvature[:, 0, 0].min() > 0 and curvature[:, 2, 2].min() > 0
    np.testing.assert_allclose(J_c, J, rtol=1e-12)
    np.testing.assert_allclose(
        gradient_c, gradient, rtol=0, atol=1e-9 * abs(gradient).max()
    )
    np.testing.assert_allclose(H_c, H, rtol=0, atol=1e-10 * abs(H).max())


@pytest.mark.parametrize(
    "form", ["coastline's", "six dof, mapped, lag from the last twist"]
)
def test_compiled_state_jacobian_is_the_states_central_differences(rng, form):
    (_, ocp), (_, data) = _ocp_pair(rng, *FORMS[form])
    U = _plans(rng, ocp, 1)[0] * 0.5
    evaluation = ocp._rollouts_and_terms(U[None], data)[0]
    Jx = ocp._state_jacobian(evaluation, data)
    h = 1e-6
    for column in range(U.size):
        step = np.zeros(U.size)
        step[column] = h
        plus, minus = (
            ocp._rollouts_and_terms(
                (U.reshape(-1) + sign * step).reshape(U.shape)[None], data
            )[0]
            for sign in (1.0, -1.0)
        )
        numeric = (plus.x_traj - minus.x_traj).reshape(-1) / (2.0 * h)
        np.testing.assert_allclose(Jx[column], numeric, rtol=0, atol=2e-6)


def test_compiled_marks_what_numpy_marks_undefined(rng):
    (numpy_ocp, compiled_ocp), (numpy_data, compiled_data) = _ocp_pair(
        rng, *FORMS["coastline's"]
    )
    inside = np.zeros((HORIZON, 4))
    past = inside.copy()
    past[3, 1] = 1.2 * numpy_ocp.nu_max[1]
    plans = np.stack([inside, past])
    expected = numpy_ocp._rollouts_and_terms(plans, numpy_data)
    got = compiled_ocp._rollouts_and_terms(plans, compiled_data)
    assert [e.J == np.inf for e in expected] == [False, True]
    assert [g.J == np.inf for g in got] == [False, True]
    # A centroid outside the field of view crosses the state barrier.
    for data in (numpy_data, compiled_data):
        data.state = data.state + [2.0, 0.0, 0.0, 0.0]
    assert numpy_ocp._rollouts_and_terms(inside[None], numpy_data)[0].J == np.inf
    assert compiled_ocp._rollouts_and_terms(inside[None], compiled_data)[0].J == np.inf
    # A polygon whose vertices collapse onto a line degenerates.
    for data in (numpy_data, compiled_data):
        data.vertices = data.vertices * [1.0, 0.0]
        data.motion_map = None
    degenerate = [
        ocp._rollouts_and_terms(inside[None], data)[0]
        for ocp, data in ((numpy_ocp, numpy_data), (compiled_ocp, compiled_data))
    ]
    for evaluation in degenerate:
        assert evaluation.J == np.inf and evaluation.x_traj is None
        assert evaluation.error.startswith("step 0: the polygon is degenerate")


def test_the_printed_g_is_evaluated_by_numpy(rng):
    fields = {"g_form": "paper"}
    (numpy_ocp, compiled_ocp), (numpy_data, compiled_data) = _ocp_pair(rng, fields, {})
    U = _plans(rng, numpy_ocp, 1)[0]
    assert compiled_ocp.cost(U, compiled_data) == numpy_ocp.cost(U, numpy_data)


def test_an_unknown_evaluation_is_refused():
    with pytest.raises(
        ValueError, match=r"MpcConfig.evaluation must be one of .*'fast'"
    ):
        MpcConfig(evaluation="fast")
