"""The visual-servoing NMPC: its model additions, cost, closed loop,
failure handling and Drake system."""

import numpy as np
import pytest
from conftest import TEST_Q, TEST_R4, random_polygon, square
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from control.config import STATS_FIELDS, Fallback, MpcConfig
from control.mpc import VisualServoMpc
from control.ocp_data import SolverOutcome
from model.barriers import (
    StateBarrierParams,
    bump_and_derivative,
    bump_second_derivative,
    input_barrier_and_gradient,
    input_barrier_hessian,
    state_barrier_and_gradient,
    state_barrier_curvature,
)
from model.fast_increments import euler_step_jacobians, state_increments
from model.fast_prediction import vertex_rollout
from model.frames import level_twist_to_heading_command
from model.polygon import polygon_state
from model.prediction import euler_step, rollout
from model.status import FeatureStatus
from systems.vs_nmpc import VisualServoMpcSystem

# The closed loops' weights of dof 6: conftest's, with wx and wy.
TEST_R6 = (5.0, 10.0, 30.0, 20.0, 20.0, 5.0)


X_DESIRED = polygon_state(square([0.0, 0.0], 0.3, 0.0))


# ------------------------------------------------------------ model additions


@pytest.mark.parametrize("g_form", ["exact", "paper"])
def test_step_jacobians_match_finite_differences(rng, g_form):
    s = random_polygon(rng, 6)
    x = polygon_state(s)
    nu = rng.normal(0, 0.4, 6)
    ds_dt = rng.normal(0, 0.1, (6, 2))
    Z, dt, h = 2.5, 0.05, 1e-6
    jac = euler_step_jacobians(s, nu, Z, dt, ds_dt, g_form)
    s_next, x_next = euler_step(s, x, nu, Z, dt, ds_dt, g_form)
    np.testing.assert_allclose(jac.s_next[0], s_next, atol=1e-15)
    np.testing.assert_allclose(x + jac.x_increment[0], x_next, atol=1e-14)
    ds_ds = jac.ds_ds[0]
    for i in range(12):
        e = np.zeros(12)
        e[i] = h
        plus = euler_step(s + e.reshape(6, 2), x, nu, Z, dt, ds_dt, g_form)
        minus = euler_step(s - e.reshape(6, 2), x, nu, Z, dt, ds_dt, g_form)
        np.testing.assert_allclose(
            ds_ds[:, i], (plus[0] - minus[0]).reshape(-1) / (2 * h), atol=1e-8
        )
        np.testing.assert_allclose(
            jac.dx_ds[0, :, i], (plus[1] - minus[1]) / (2 * h), atol=1e-7
        )
    for i in range(6):
        e = np.zeros(6)
        e[i] = h
        plus = euler_step(s, x, nu + e, Z, dt, ds_dt, g_form)
        minus = euler_step(s, x, nu - e, Z, dt, ds_dt, g_form)
        np.testing.assert_allclose(
            jac.ds_dnu[0, :, i], (plus[0] - minus[0]).reshape(-1) / (2 * h), atol=1e-8
        )
        np.testing.assert_allclose(
            jac.dx_dnu[0, :, i], (plus[1] - minus[1]) / (2 * h), atol=1e-7
        )


@pytest.mark.parametrize("g_form", ["exact", "paper"])
def test_fast_rollout_matches_rollout(rng, g_form):
    s = random_polygon(rng, 7)
    x = polygon_state(s)
    nus = rng.normal(0, 0.3, (8, 6))
    ds_dt = rng.normal(0, 0.1, (7, 2))
    s_traj, x_traj = rollout(s, x, nus, 2.0, 0.05, ds_dt, g_form)
    fast = vertex_rollout(s, nus, 2.0, 0.05, ds_dt)
    np.testing.assert_allclose(fast, s_traj, atol=1e-14)
    increments = state_increments(fast, nus, 2.0, 0.05, ds_dt, g_form)
    np.testing.assert_allclose(
        x + np.cumsum(increments, axis=0), x_traj[1:], atol=1e-13
    )
    jac = euler_step_jacobians(fast[:-1], nus, 2.0, 0.05, ds_dt, g_form)
    np.testing.assert_allclose(jac.x_increment, increments, atol=1e-14)


def test_step_jacobians_reject_degenerate_polygon():
    collinear = np.array([[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.3]])
    with pytest.raises(ValueError, match="degenerate"):
        euler_step_jacobians(collinear, np.zeros(6), 2.0, 0.05)


def test_barrier_second_derivatives_match_finite_differences():
    h = 1e-6
    rho = np.linspace(0.05, 0.95, 9)
    numeric = (bump_and_derivative(rho + h)[1] - bump_and_derivative(rho - h)[1]) / (
        2 * h
    )
    np.testing.assert_allclose(bump_second_derivative(rho), numeric, atol=1e-6)
    params = StateBarrierParams()
    x_desired = np.array([0.0, 0.0, np.log(0.5), 0.0])
    states = np.array(
        [
            [1.2, 0.1, np.log(0.3), 0.1],
            [0.1, -0.8, np.log(0.08), 0.0],
            [-1.1, 0.7, np.log(3.95), 0.3],
        ]
    )
    H = state_barrier_curvature(states, params)
    for x, H_x in zip(states, H, strict=True):
        numeric = np.zeros((4, 4))
        for j in range(4):
            e = np.zeros(4)
            e[j] = h
            plus = state_barrier_and_gradient(x + e, x_desired, params)[1][0]
            minus = state_barrier_and_gradient(x - e, x_desired, params)[1][0]
            numeric[:, j] = (plus - minus) / (2 * h)
        # Equal where the exact Hessian is positive semidefinite; here it is.
        np.testing.assert_allclose(H_x, numeric, rtol=1e-5, atol=1e-3)
    nu = np.array([[0.3, -0.9, 0.0, 0.45]])
    nu_max = np.array([1.0, 1.0, 1.0, 0.5])
    numeric = np.array(
        [
            (
                input_barrier_and_gradient(nu + h * e, nu_max)[1]
                - input_barrier_and_gradient(nu - h * e, nu_max)[1]
            )[0, i]
            / (2 * h)
            for i, e in enumerate(np.eye(4))
        ]
    )
    np.testing.assert_allclose(input_barrier_hessian(nu, nu_max)[0], numeric, rtol=1e-5)


# ------------------------------------------------------------------ config


@pytest.mark.parametrize(
    "field, value",
    [
        ("horizon", 0),
        ("dt", 0.0),
        ("dt", -0.1),
        ("Q", (650.0, 0.0, 1.0, 180.0)),
        ("P", (650.0, 650.0, -1.0, 180.0)),
        ("R", (5.0, 10.0, 300.0, 0.0)),
        ("R", (5.0, 10.0, 300.0)),
        ("nu_max", (1.0, 1.0, 0.0, 0.5, 0.5, 0.5)),
        ("nu_max", (1.0, 1.0, 1.0, 0.5, 0.5, -0.5)),
        ("dof", 5),
        ("solver", "newton"),
        ("qp_solver", "gurobi"),
        ("g_form", "printed"),
        ("max_consecutive_failures", -1),
        ("max_solve_time", 0.0),
    ],
)
def test_bad_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        MpcConfig(**{field: value})


def test_dof_6_needs_six_weights():
    with pytest.raises(ValueError, match="R"):
        MpcConfig(dof=6)
    assert MpcConfig(dof=6, R=TEST_R6).dof == 6
    # A string is YAML's business (LoadScenario types it), not the config's.
    with pytest.raises(ValueError, match="dof"):
        MpcConfig(dof="6", R=TEST_R6)


def test_bad_data_raises_and_infeasible_goal_raises():
    mpc = VisualServoMpc(MpcConfig(solver="rti"))
    s = square([0.1, 0.0], 0.25, 0.1)
    with pytest.raises(ValueError, match="depth"):
        mpc.solve(s, -1.0, X_DESIRED)
    with pytest.raises(ValueError, match="vertices"):
        mpc.solve(s[:, :1], 2.0, X_DESIRED)
    with pytest.raises(ValueError, match="x_desired"):
        mpc.solve(s, 2.0, np.array([5.0, 0.0, 0.0, 0.0]))


# -------------------------------------------------------------------- cost


@pytest.mark.parametrize(
    "dof, g_form, with_drift",
    [(4, "exact", True), (6, "exact", False), (6, "paper", True)],
)
def test_cost_gradient_matches_finite_differences(rng, dof, g_form, with_drift):
    config = MpcConfig(dof=dof, R=TEST_R4 if dof == 4 else TEST_R6, g_form=g_form)
    mpc = VisualServoMpc(config)
    s = random_polygon(rng, 6, center=(0.5, -0.3))
    ds_dt = rng.normal(0, 0.05, (6, 2)) if with_drift else None
    # A plan near the limits and with the centroid in the barrier's margin.
    U = rng.uniform(-0.6, 0.6, (config.horizon, dof)) * 0.4
    J, gradient = mpc.cost_and_gradient(U, s, 2.0, X_DESIRED, ds_dt)
    assert np.isfinite(J)
    h = 1e-6
    numeric = np.zeros_like(U)
    for index in np.ndindex(U.shape):
        e = np.zeros_like(U)
        e[index] = h
        plus = mpc.cost_and_gradient(U + e, s, 2.0, X_DESIRED, ds_dt)[0]
        minus = mpc.cost_and_gradient(U - e, s, 2.0, X_DESIRED, ds_dt)[0]
        numeric[index] = (plus - minus) / (2 * h)
    np.testing.assert_allclose(gradient, numeric, rtol=1e-5, atol=1e-5)
    # The Gauss-Newton path (forward sensitivities) gives the same J and
    # gradient, and a symmetric positive definite Hessian.
    J_gn, gradient_gn, H = mpc.gauss_newton(U, s, 2.0, X_DESIRED, ds_dt)
    assert J_gn == pytest.approx(J, rel=1e-12)
    np.testing.assert_allclose(gradient_gn, gradient.reshape(-1), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(H, H.T, atol=1e-9)
    assert np.linalg.eigvalsh(H).min() > 0


def test_cost_is_infinite_outside_the_barriers():
    mpc = VisualServoMpc(MpcConfig())
    s = square([1.3, 0.0], 0.1, 0.0)
    U = np.zeros((10, 4))
    U[:, 0] = -0.9  # moves the image to +x, out of the field of view
    J, gradient = mpc.cost_and_gradient(U, s, 1.0, X_DESIRED)
    assert J == np.inf and np.all(gradient == 0)


# ------------------------------------------------------------- closed loop


def simulate(mpc, s, Z, duration, ds_dt=None, substeps=10):
    """Closed loop with a kinematic camera above a planar target parallel
    to the image: the true model (model.prediction) at dt / substeps, the
    depth changing as Z' = -vz."""
    dt = mpc.config.dt
    h = dt / substeps
    log = []
    for _ in range(round(duration / dt)):
        nu, stats = mpc.solve(s, Z, X_DESIRED, ds_dt)
        log.append((nu, stats, s.copy()))
        for _ in range(substeps):
            s, _ = euler_step(s, np.zeros(4), nu, Z, h, ds_dt)
            Z -= nu[2] * h
    return s, Z, log


INITIAL_POLYGONS = [
    # centre, half size, angle [rad], depth [m]
    ((0.45, -0.35), 0.22, 0.35, 2.0),
    ((-0.6, 0.4), 0.3, -0.3, 2.5),
    ((0.2, 0.5), 0.38, 0.2, 1.5),
    # Starts inside both barriers' margins (L1, L2 < 1).
    ((1.25, 0.5), 0.13, 0.05, 2.0),
]
# Bounds on |e| after DURATION s: centroid [normalized], log area, tan(a).
DURATION = 6.0
E_BOUNDS = np.array([2e-3, 2e-3, 2e-2, 5e-3])


def check_run(mpc, log, config):
    bounds = mpc.barrier.fov_bounds
    nu_max = np.asarray(config.nu_max)
    for nu, stats, s in log:
        assert stats.success, stats.status
        assert np.all(np.isfinite(nu)) and np.all(np.abs(nu) < nu_max)
        if config.dof == 4:
            assert nu[3] == 0.0 and nu[4] == 0.0
        # Every vertex stays in the field of view, the barriers finite.
        assert np.all((s[:, 0] > bounds[0]) & (s[:, 0] < bounds[1]))
        assert np.all((s[:, 1] > bounds[2]) & (s[:, 1] < bounds[3]))
        assert stats.L1 > 0 and stats.L2 > 0 and np.isfinite(stats.cost)
        assert stats.plan.shape == (config.horizon, 6)
        assert stats.predicted_states.shape == (config.horizon + 1, 4)


@pytest.mark.parametrize("center, half, angle, Z", INITIAL_POLYGONS)
def test_closed_loop_rti_converges_within_limits(center, half, angle, Z):
    config = MpcConfig(solver="rti", Q=TEST_Q, P=TEST_Q, R=TEST_R4)
    mpc = VisualServoMpc(config)
    s, _, log = simulate(mpc, square(center, half, angle), Z, DURATION)
    check_run(mpc, log, config)
    assert np.all(np.abs(polygon_state(s) - X_DESIRED) < E_BOUNDS)
    if center[0] > 1.0:
        assert log[0][1].L1 < 0.7 and log[0][1].L2 < 0.7


def test_closed_loop_ipopt_agrees_with_rti():
    center, half, angle, Z = INITIAL_POLYGONS[0]
    trajectories = {}
    for solver in ("ipopt", "rti"):
        config = MpcConfig(
            solver=solver, Q=TEST_Q, P=TEST_Q, R=TEST_R4, max_solve_time=10.0
        )
        mpc = VisualServoMpc(config)
        s, _, log = simulate(mpc, square(center, half, angle), Z, 3.0)
        check_run(mpc, log, config)
        trajectories[solver] = np.array([polygon_state(entry[2]) for entry in log])
    error = {k: np.abs(v - X_DESIRED).sum() for k, v in trajectories.items()}
    assert error["rti"] == pytest.approx(error["ipopt"], rel=0.02)


def test_newton_steps_agree_with_box_constrained_qps():
    """The RTI's unconstrained Newton step (the default "newton") and the
    box-constrained QP (Clarabel) give the same closed loop; with tight
    limits the Newton step, cut at the boundary, stays inside them."""
    center, half, angle, Z = INITIAL_POLYGONS[1]
    trajectories = {}
    for qp_solver in ("newton", "clarabel"):
        config = MpcConfig(
            solver="rti", qp_solver=qp_solver, Q=TEST_Q, P=TEST_Q, R=TEST_R4,
            nu_max=[0.15, 0.15, 0.1, 0.5, 0.5, 0.05],
        )  # fmt: skip
        mpc = VisualServoMpc(config)
        s, _, log = simulate(mpc, square(center, half, angle), Z, 3.0)
        check_run(mpc, log, config)
        trajectories[qp_solver] = np.array([polygon_state(e[2]) for e in log])
    error = {k: np.abs(v - X_DESIRED).sum() for k, v in trajectories.items()}
    assert error["newton"] == pytest.approx(error["clarabel"], rel=0.01)
    # The tight limits shape the plan: with the default ones the first
    # twist is beyond them.
    wide = VisualServoMpc(MpcConfig(solver="rti", Q=TEST_Q, P=TEST_Q, R=TEST_R4))
    nu, _ = wide.solve(square(center, half, angle), Z, X_DESIRED)
    assert abs(nu[0]) > 0.15


def test_closed_loop_six_dof_with_target_motion():
    config = MpcConfig(solver="rti", dof=6, Q=TEST_Q, P=TEST_Q, R=TEST_R6)
    mpc = VisualServoMpc(config)
    drift = np.tile([0.03, -0.02], (4, 1))
    s, _, log = simulate(mpc, square((-0.4, 0.3), 0.25, -0.25), 2.0, DURATION, drift)
    check_run(mpc, log, config)
    assert np.all(np.abs(polygon_state(s) - X_DESIRED) < E_BOUNDS)


# ---------------------------------------------------------------- failures


@pytest.mark.parametrize("solver", ["rti", "ipopt"])
@pytest.mark.parametrize("injected", ["flag", "nan", "out_of_bounds"])
def test_injected_failure_falls_back_then_hovers(monkeypatch, solver, injected):
    config = MpcConfig(solver=solver, max_consecutive_failures=2, max_solve_time=10.0)
    mpc = VisualServoMpc(config)
    s = square((0.3, -0.2), 0.25, 0.2)
    nu_max = np.asarray(config.nu_max)
    _, first = mpc.solve(s, 2.0, X_DESIRED)
    assert first.success
    real = mpc.solver.solve

    def broken(U0, data):
        outcome = real(U0, data)
        if injected == "flag":
            return SolverOutcome(outcome.plan, False, outcome.iterations, "injected")
        if injected == "nan":
            U = np.full_like(outcome.plan, np.nan)
            return SolverOutcome(U, True, outcome.iterations, "injected")
        return SolverOutcome(2 * U0 + 2.0, True, outcome.iterations, "injected")

    monkeypatch.setattr(mpc.solver, "solve", broken)
    expected = [Fallback.SHIFTED_PLAN, Fallback.SHIFTED_PLAN, Fallback.HOVER]
    for k, fallback in enumerate(expected, start=1):
        nu, stats = mpc.solve(s, 2.0, X_DESIRED)
        assert not stats.success and stats.fallback == fallback
        assert stats.status in ("solver_failure", "non_finite", "out_of_bounds")
        assert np.all(np.isfinite(nu)) and np.all(np.abs(nu) < nu_max)
        assert np.all(np.isfinite(stats.to_vector()))
        if fallback == Fallback.SHIFTED_PLAN:
            np.testing.assert_array_equal(nu, first.plan[k])
            assert stats.consecutive_failures == k
        else:
            np.testing.assert_array_equal(nu, np.zeros(6))
    monkeypatch.setattr(mpc.solver, "solve", real)
    nu, stats = mpc.solve(s, 2.0, X_DESIRED)
    assert stats.success and stats.fallback == Fallback.NONE


def test_ipopt_iteration_cap_is_a_failure():
    mpc = VisualServoMpc(MpcConfig(max_iterations=1, max_solve_time=10.0))
    nu, stats = mpc.solve(square((0.5, -0.3), 0.2, 0.3), 2.0, X_DESIRED)
    assert stats.status == "solver_failure" and stats.fallback == Fallback.HOVER
    np.testing.assert_array_equal(nu, np.zeros(6))


def test_lost_and_degenerate_targets_hover():
    mpc = VisualServoMpc(MpcConfig(solver="rti"))
    s = square((0.3, -0.2), 0.25, 0.2)
    assert mpc.solve(s, 2.0, X_DESIRED)[1].success
    nu, stats = mpc.lost_target()
    assert stats.status == "lost_target" and stats.fallback == Fallback.HOVER
    np.testing.assert_array_equal(nu, np.zeros(6))
    collinear = np.array([[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.3]])
    nu, stats = mpc.solve(collinear, 2.0, X_DESIRED)
    assert stats.status == "degenerate" and not stats.success
    np.testing.assert_array_equal(nu, np.zeros(6))
    # Outside the barriers' set (area below its bound) is no crash either.
    nu, stats = mpc.solve(square((0.0, 0.0), 0.05, 0.0), 2.0, X_DESIRED)
    assert stats.status == "infeasible_state"
    np.testing.assert_array_equal(nu, np.zeros(6))


# ------------------------------------------------------------------ system


def build(status=FeatureStatus.VALID, connect_optional=True):
    config = MpcConfig(solver="rti")
    s = square((0.3, -0.2), 0.25, 0.2)
    builder = DiagramBuilder()
    system = builder.AddSystem(VisualServoMpcSystem(config, num_vertices=4))
    sources = {
        "vertices": s.reshape(-1),
        "depth": [2.0],
        "x_desired": X_DESIRED,
    }
    if connect_optional:
        sources |= {
            "state": polygon_state(s),
            "status": [float(status)],
            "target_motion": np.zeros(8),
        }
    for name, value in sources.items():
        source = builder.AddSystem(ConstantVectorSource(np.asarray(value, float)))
        builder.Connect(source.get_output_port(), system.GetInputPort(name))
    diagram = builder.Build()
    return diagram, system, s, config


def test_system_ports():
    system = VisualServoMpcSystem(MpcConfig(), num_vertices=5)
    sizes = {
        "vertices": 10,
        "state": 4,
        "depth": 1,
        "status": 1,
        "x_desired": 4,
        "target_motion": 10,
    }
    for name, size in sizes.items():
        assert system.GetInputPort(name).size() == size
    outputs = {"camera_twist": 6, "heading_command": 4, "stats": len(STATS_FIELDS)}
    for name, size in outputs.items():
        assert system.GetOutputPort(name).size() == size
    with pytest.raises(ValueError, match="num_vertices"):
        VisualServoMpcSystem(MpcConfig(), num_vertices=2)


@pytest.mark.parametrize("connect_optional", [True, False])
def test_system_solves_periodically_and_holds(connect_optional):
    diagram, system, s, config = build(connect_optional=connect_optional)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    system_context = system.GetMyContextFromRoot(context)
    simulator.AdvanceTo(0.01)
    reference = VisualServoMpc(config)
    nu_expected, _ = reference.solve(s, 2.0, X_DESIRED)
    twist = system.GetOutputPort("camera_twist").Eval(system_context)
    np.testing.assert_allclose(twist, nu_expected, atol=1e-12)
    # Held until the next update at t = 0.05.
    simulator.AdvanceTo(0.049)
    np.testing.assert_array_equal(
        system.GetOutputPort("camera_twist").Eval(system_context), twist
    )
    heading = system.GetOutputPort("heading_command").Eval(system_context)
    np.testing.assert_allclose(heading, level_twist_to_heading_command(twist))
    stats = system.GetOutputPort("stats").Eval(system_context)
    assert stats[STATS_FIELDS.index("success")] == 1.0
    assert stats[STATS_FIELDS.index("fallback")] == float(Fallback.NONE)
    # The inputs are constant: the next solve starts from the shifted plan.
    simulator.AdvanceTo(0.06)
    nu_second, _ = reference.solve(s, 2.0, X_DESIRED)
    np.testing.assert_allclose(
        system.GetOutputPort("camera_twist").Eval(system_context),
        nu_second,
        atol=1e-12,
    )


@pytest.mark.parametrize("status", [FeatureStatus.LOST, FeatureStatus.DEGENERATE])
def test_system_hovers_on_lost_target(status):
    diagram, system, _, _ = build(status=status)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.01)
    system_context = system.GetMyContextFromRoot(simulator.get_context())
    np.testing.assert_array_equal(
        system.GetOutputPort("camera_twist").Eval(system_context), np.zeros(6)
    )
    stats = system.GetOutputPort("stats").Eval(system_context)
    assert stats[STATS_FIELDS.index("fallback")] == float(Fallback.HOVER)
    assert np.all(np.isfinite(stats))
