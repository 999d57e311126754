"""A seed reproduces an IPOPT-in-the-loop run exactly, whatever the load.

With ``MpcConfig.deterministic`` (the default) IPOPT stops by its
iteration cap and tolerances alone, never by wall time, so two runs of one
seed make the same solves; only the measured solve times differ.
"""

import numpy as np

from control.config import STATS_FIELDS
from diagrams.coastline import MakeCoastlineTrackingDiagram
from diagrams.scenario_io import LoadScenario
from diagrams.simulation import RunScenario


def _run():
    scenario = LoadScenario(data=["duration: 2.0", "mpc: {solver: ipopt}", "seed: 3"])
    built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
    return RunScenario(built, scenario, progress=False)


def test_two_ipopt_runs_of_one_seed_are_identical():
    first, second = _run(), _run()
    assert first.termination == second.termination == "completed"
    solved = first.mpc_stats[:, STATS_FIELDS.index("success")] == 1
    assert np.sum(solved) >= 10
    timing = STATS_FIELDS.index("solve_time")
    keep = [i for i in range(len(STATS_FIELDS)) if i != timing]
    np.testing.assert_array_equal(first.mpc_stats[:, keep], second.mpc_stats[:, keep])
    for name in ("features", "status", "camera_twist", "vehicle_state"):
        np.testing.assert_array_equal(getattr(first, name), getattr(second, name))
