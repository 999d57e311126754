"""The solver-fault injector: failures reach the fallback, the run goes on."""

import numpy as np
import pytest

from control.config import STATS_FIELDS, Fallback, MpcConfig
from control.faults import (
    FaultRateConfig,
    InjectedSolverException,
    SolverFaultInjector,
    SolverFaultsConfig,
    TimeWindowConfig,
)
from control.mpc import VisualServoMpc
from diagrams.coastline import MakeCoastlineTrackingDiagram
from diagrams.scenario_io import LoadScenario
from diagrams.simulation import RunScenario
from model.polygon import polygon_state

# A square seen from 2 m, vertices 0 and 1 on its right edge, and the
# centred square the NMPC steers it to.
SQUARE = np.array([[0.55, -0.45], [0.55, 0.05], [0.05, 0.05], [0.05, -0.45]])
DESIRED = polygon_state(np.array([[0.3, -0.3], [0.3, 0.3], [-0.3, 0.3], [-0.3, -0.3]]))


def test_injector_precedence_outage_window_and_reset():
    config = SolverFaultsConfig(
        failure=FaultRateConfig(rate=0.3),
        exception=FaultRateConfig(rate=0.2, burst_length=2),
        outages=[TimeWindowConfig(start=1.0, duration=0.5)],
    )
    injector = SolverFaultInjector(config, period=0.05, seed=3)
    faults = [injector.fault(k) for k in range(2000)]
    # Solves 20 .. 29 are at 1.0 .. 1.45 s: all in the outage.
    assert faults[20:30] == ["outage"] * 10
    assert faults[19] != "outage" and faults[30] != "outage"
    outside = [f for k, f in enumerate(faults) if not 20 <= k < 30]
    assert outside.count("exception") / len(outside) == pytest.approx(0.2, abs=0.03)
    # A failure where no exception: 0.3 of the remaining 0.8.
    assert outside.count("failure") / len(outside) == pytest.approx(0.24, abs=0.03)
    U0 = np.zeros((3, 4))
    seen = []
    for _ in range(40):
        try:
            outcome = injector.consult(U0)
            seen.append("" if outcome is None else outcome.message.split()[1])
        except InjectedSolverException:
            seen.append("exception")
    assert seen == faults[:40]
    injector.reset()
    assert injector.solves == 0
    again = SolverFaultInjector(config, period=0.05, seed=3)
    assert [again.fault(k) for k in range(2000)] == faults


@pytest.mark.parametrize(
    "fault, status",
    [("failure", "solver_failure"), ("exception", "solver_exception")],
)
def test_injected_faults_reach_the_fallback(fault, status):
    mpc = VisualServoMpc(MpcConfig(solver="rti", max_consecutive_failures=2))
    nu, stats = mpc.solve(SQUARE, 2.0, DESIRED)
    assert stats.status == "solved"
    config = SolverFaultsConfig(**{fault: FaultRateConfig(rate=1.0)})
    mpc.inject_faults(SolverFaultInjector(config, period=0.05, seed=0))
    fallbacks = []
    for _ in range(4):
        nu, stats = mpc.solve(SQUARE, 2.0, DESIRED)
        assert stats.status == status and not stats.success
        assert np.all(np.isfinite(nu))
        fallbacks.append(stats.fallback)
    # The shifted plan while allowed, then hover.
    assert fallbacks[:2] == [Fallback.SHIFTED_PLAN] * 2
    assert fallbacks[2:] == [Fallback.HOVER] * 2
    if fault == "exception":
        assert stats.solver_status.startswith("InjectedSolverException")
    # No faults again: it solves.
    mpc.inject_faults(None)
    assert mpc.solve(SQUARE, 2.0, DESIRED)[1].status == "solved"


def test_a_closed_loop_with_solver_faults_runs_on_and_reproduces():
    documents = [
        "duration: 1.0",
        "faults: {solver: {failure: {rate: 0.4}, exception: {rate: 0.2}}}",
    ]
    runs = []
    for _ in range(2):
        scenario = LoadScenario(data=documents)
        built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
        runs.append(RunScenario(built, scenario, progress=False))
    result = runs[0]
    assert result.termination == "completed"
    success = result.mpc_stats[:, STATS_FIELDS.index("success")]
    injector = SolverFaultInjector(
        scenario.faults.solver, scenario.mpc.dt, scenario.seed
    )
    # Each control period with the target in view consults the injector
    # once (the first period, before any frame, does not): at least the
    # injected solves fail, and the run goes on through them.
    injected = sum(injector.fault(k) != "" for k in range(len(success) - 1))
    assert injected >= 6
    assert np.sum(success == 0) >= injected
    assert np.sum(success == 1) >= 5
    assert np.all(np.isfinite(result.camera_twist))
    np.testing.assert_array_equal(runs[1].camera_twist, result.camera_twist)
    np.testing.assert_array_equal(runs[1].mpc_stats[:, 0], success)
