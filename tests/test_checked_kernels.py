"""The NMPC's unchecked inner-loop kernels give the checked functions'
results to the bit, and a zero twist reference is the paper's cost."""

import numpy as np
import pytest
from conftest import TEST_Q, TEST_R4, random_polygon

from model.barriers import StateBarrierParams, input_barrier_and_gradient
from model.cost import stage_costs_and_gradients
from model.fast_increments import checked_state_increments, state_increments
from model.fast_prediction import checked_vertex_rollout, vertex_rollout


def _twists(rng, n, level):
    nus = rng.normal(0.0, 0.3, (n, 6))
    if level:
        nus[:, 3:5] = 0.0  # the affine flow
    return nus


@pytest.mark.parametrize("level", [True, False])
@pytest.mark.parametrize("drift", [False, True])
@pytest.mark.parametrize("mapped", [False, True])
def test_checked_rollout_is_the_rollout_to_the_bit(rng, level, drift, mapped):
    N = 6
    s = random_polygon(rng, N)
    nus = _twists(rng, 10, level)
    ds_dt = rng.normal(0.0, 0.1, (N, 2)) if drift else None
    K = np.eye(2 * N) + rng.normal(0.0, 0.05, (2 * N, 2 * N)) if mapped else None
    expected = vertex_rollout(s, nus, 2.0, 0.05, ds_dt, K)
    np.testing.assert_array_equal(
        checked_vertex_rollout(s, nus, 2.0, 0.05, ds_dt, K), expected
    )


@pytest.mark.parametrize("g_form", ["exact", "paper"])
def test_checked_increments_are_the_increments_to_the_bit(rng, g_form):
    N = 5
    s = random_polygon(rng, N)
    nus = _twists(rng, 8, level=False)
    ds_dt = rng.normal(0.0, 0.1, (N, 2))
    s_traj = vertex_rollout(s, nus, 2.0, 0.05, ds_dt)
    expected = state_increments(s_traj, nus, 2.0, 0.05, ds_dt, g_form)
    np.testing.assert_array_equal(
        checked_state_increments(s_traj, nus, 2.0, 0.05, ds_dt, g_form), expected
    )


def test_checked_increments_still_reject_a_degenerate_polygon():
    collinear = np.array([[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.3]])
    s_traj = np.stack([collinear, collinear])
    with pytest.raises(ValueError, match="degenerate"):
        checked_state_increments(s_traj, np.zeros((1, 6)), 2.0, 0.05)


def test_a_zero_twist_reference_is_the_recentred_cost_written_out(rng):
    # The recentring at nu_ref subtracts B_nu(nu_ref) and its slope there;
    # at zero both are zero, which the cost relies on to skip it.
    params = StateBarrierParams()
    x_desired = np.array([0.1, -0.05, np.log(0.5), 0.2])
    x = x_desired + rng.normal(0.0, 0.05, (10, 4))
    nu_max = np.array([2.0, 2.0, 1.0, 0.5])
    nu = rng.uniform(-0.9, 0.9, (10, 4)) * nu_max
    args = (x, nu, x_desired, TEST_Q, TEST_R4, params, nu_max)
    F, dF_dx, dF_dnu = stage_costs_and_gradients(*args, nu_reference=np.zeros(4))
    B_0, dB_0 = input_barrier_and_gradient(np.zeros((1, 4)), nu_max)
    assert B_0[0] == 0.0 and not dB_0.any()
    F_paper, dF_dx_paper, dF_dnu_paper = stage_costs_and_gradients(*args)
    assert np.isfinite(F_paper).all()
    B, dB = input_barrier_and_gradient(nu, nu_max)
    np.testing.assert_array_equal(F, F_paper)
    np.testing.assert_array_equal(dF_dx, dF_dx_paper)
    np.testing.assert_array_equal(dF_dnu, dF_dnu_paper)
    # And the recentring itself, where the reference is not zero.
    reference = 0.2 * nu_max
    F_ref, _, dF_dnu_ref = stage_costs_and_gradients(*args, nu_reference=reference)
    B_r, dB_r = input_barrier_and_gradient(reference[None, :], nu_max)
    d = nu - reference
    np.testing.assert_allclose(
        F_ref - F_paper,
        (d * d) @ np.asarray(TEST_R4)
        - (nu * nu) @ np.asarray(TEST_R4)
        - B_r[0]
        - d @ dB_r[0],
        rtol=1e-12,
        atol=1e-12,
    )
    np.testing.assert_allclose(
        dF_dnu_ref, 2.0 * np.asarray(TEST_R4) * d + dB - dB_r[0], rtol=1e-12
    )


@pytest.mark.parametrize("mapped", [False, True])
def test_the_affine_flows_step_matrices_are_the_general_forms(rng, mapped):
    from model.fast_prediction import (
        _flow_terms,
        _general_flow_jacobian,
        _step_matrices,
    )

    N, n, dt = 5, 6, 0.05
    z = random_polygon(rng, N).view(np.complex128)[:, 0] * np.ones((n, 1))
    nus = _twists(rng, n, level=True)
    K = np.eye(2 * N) + rng.normal(0.0, 0.05, (2 * N, 2 * N)) if mapped else None
    rate = _flow_terms(nus, 2.0, dt)[0]
    a, wz = rate.real[:, None], -rate.imag[:, None]
    wx, wy = dt * nus[:, 3, None], dt * nus[:, 4, None]
    D = _general_flow_jacobian(z, a, wz, wx, wy)
    if K is not None:
        D = K @ D
    np.testing.assert_array_equal(
        _step_matrices(rate, nus, z, dt, K), np.eye(2 * N) + D
    )


@pytest.mark.parametrize("mapped", [False, True])
@pytest.mark.parametrize("forms", ["level", "mixed", "fast"])
def test_stacked_rollouts_are_each_plans_rollout_to_the_bit(rng, mapped, forms):
    from model.fast_prediction import checked_vertex_rollouts

    N = 5
    s = random_polygon(rng, N)
    nus = np.stack([_twists(rng, 8, level=True) for _ in range(3)])
    if forms == "mixed":
        nus[1, :, 3:5] = rng.normal(0.0, 0.2, (8, 2))  # one plan not affine
    elif forms == "fast":
        nus[2, 0, 2] = 25.0  # one plan past the closed form's rate bound
    ds_dt = rng.normal(0.0, 0.1, (N, 2))
    K = np.eye(2 * N) + rng.normal(0.0, 0.05, (2 * N, 2 * N)) if mapped else None
    stacked = checked_vertex_rollouts(s, nus, 2.0, 0.05, ds_dt, K)
    for plan, rollout in zip(nus, stacked, strict=True):
        np.testing.assert_array_equal(
            rollout, checked_vertex_rollout(s, plan, 2.0, 0.05, ds_dt, K)
        )
    increments = checked_state_increments(stacked, nus, 2.0, 0.05, ds_dt)
    for plan, rollout, increment in zip(nus, stacked, increments, strict=True):
        np.testing.assert_array_equal(
            increment, checked_state_increments(rollout, plan, 2.0, 0.05, ds_dt)
        )


def _ocp_and_data(rng, dof=4, **config):
    from control.config import MpcConfig
    from control.ocp import VisualServoOcp
    from model.polygon import polygon_state

    R = TEST_R4 if dof == 4 else (5.0, 10.0, 30.0, 20.0, 20.0, 5.0)
    mpc = MpcConfig(horizon=6, dof=dof, Q=TEST_Q, P=TEST_Q, R=R, **config)
    ocp = VisualServoOcp(mpc, StateBarrierParams())
    s = random_polygon(rng, 5, scale=0.5)
    x_desired = polygon_state(random_polygon(rng, 5, scale=0.5))
    data = ocp.make_data(s, 2.0, x_desired, rng.normal(0.0, 0.05, (5, 2)))
    data.state = polygon_state(s)
    return ocp, data


@pytest.mark.parametrize(
    "config",
    [{}, {"angle_error": "angle"}, {"g_form": "paper"}, {"dof": 6}],
)
def test_two_plans_costed_together_are_each_plans_cost(rng, config):
    dof = config.pop("dof", 4)
    ocp, data = _ocp_and_data(rng, dof, **config)
    plans = [np.zeros((6, dof)), rng.uniform(-0.3, 0.3, (6, dof)) * ocp.nu_max]
    together = ocp.costs(plans, data)
    assert ocp.evaluations == 2
    alone = []
    for U in plans:
        ocp._memo = []
        alone.append(ocp.cost(U, data))
    assert together == alone and np.all(np.isfinite(together))
    # Each is remembered: the Gauss-Newton step of either costs nothing new.
    ocp.costs(plans, data)
    ocp._memo = []
    ocp.costs(plans, data)
    evaluations = ocp.evaluations
    for U in plans:
        ocp.cost(U, data)
    assert ocp.evaluations == evaluations


def test_a_plan_past_its_limits_is_costed_as_alone(rng):
    ocp, data = _ocp_and_data(rng)
    inside = np.zeros((6, 4))
    past = np.zeros((6, 4))
    past[2, 0] = 1.5 * ocp.nu_max[0]
    together = ocp.costs([inside, past], data)
    ocp._memo = []
    assert together == [ocp.cost(inside, data), ocp.cost(past, data)]
    assert together[1] == np.inf


@pytest.mark.parametrize("mapped", [False, True])
def test_jacobians_from_a_stacks_kept_terms_are_each_plans_own(rng, mapped):
    """The increments' intermediates the cost kept for a stack of plans give
    each plan the Jacobians it gets computed alone, to the bit."""
    from model.fast_increments import (
        checked_state_increments_and_terms,
        state_increment_jacobians,
    )
    from model.fast_prediction import checked_vertex_rollouts

    N = 6
    s = random_polygon(rng, N)
    nus = np.stack([_twists(rng, 8, level=bool(b % 2)) for b in range(3)])
    ds_dt = rng.normal(0.0, 0.1, (N, 2))
    K = np.eye(2 * N) + rng.normal(0.0, 0.05, (2 * N, 2 * N)) if mapped else None
    stacked = checked_vertex_rollouts(s, nus, 2.0, 0.05, ds_dt, K)
    increments, terms = checked_state_increments_and_terms(
        stacked, nus, 2.0, 0.05, ds_dt, "exact", K
    )
    for b, (plan, rollout) in enumerate(zip(nus, stacked, strict=True)):
        model = (rollout, plan, 2.0, 0.05, ds_dt, "exact", K)
        kept = state_increment_jacobians(*model, terms=terms.plan(b))
        alone = state_increment_jacobians(*model)
        for field in ("x_increment", "d_s", "d_s_next"):
            np.testing.assert_array_equal(getattr(kept, field), getattr(alone, field))
        np.testing.assert_array_equal(kept.x_increment, increments[b])
    paper = checked_state_increments_and_terms(
        stacked[0], nus[0], 2.0, 0.05, ds_dt, "paper", K
    )
    assert paper[1] is None
