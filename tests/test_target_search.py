"""The search for a target out of view: the twist's direction, the held
controllers' memory of where the target was last seen, and a coastline
start too far inland to see the sea."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from control.config import STATS_FIELDS, Fallback
from control.moments_ibvs import MomentsIbvs, MomentsIbvsConfig
from control.policy import SearchConfig, TargetSearch
from diagrams.coastline import MakeCoastlineTrackingDiagram
from diagrams.scenario_io import LoadScenario
from diagrams.simulation import RunScenario
from model.barriers import StateBarrierParams
from model.status import FeatureStatus
from systems.moments_ibvs import MomentsIbvsSystem

FALLBACK = STATS_FIELDS.index("fallback")


def test_the_search_flies_towards_the_last_sighting_else_the_desired_side():
    search = TargetSearch(SearchConfig(speed=2.0), desired_xy=[-0.25, 0.0])
    np.testing.assert_allclose(search.twist(), [-2.0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(search.twist([0.3, 0.4]), [1.2, 1.6, 0, 0, 0, 0])
    # A sighting at the image centre gives no direction: the desired side.
    np.testing.assert_allclose(search.twist([0.01, 0.0]), [-2.0, 0, 0, 0, 0, 0])
    # Nothing to go by, or speed 0: hover (None).
    assert TargetSearch(SearchConfig(2.0), [0.0, 0.0]).twist() is None
    assert TargetSearch(SearchConfig(), [-0.25, 0.0]).twist([0.3, 0.4]) is None
    with pytest.raises(ValueError, match="speed"):
        SearchConfig(speed=-1.0)
    with pytest.raises(ValueError, match="speed"):
        SearchConfig(speed=float("nan"))


def _ibvs_system(search):
    s = np.array([[-0.1, -0.15], [0.3, -0.15], [0.3, 0.05], [-0.1, 0.05]])
    desired, area = MomentsIbvs.DesiredFeatures(s, 10.0)
    law = MomentsIbvs(MomentsIbvsConfig(), desired, 10.0, area)
    builder = DiagramBuilder()
    system = builder.AddSystem(
        MomentsIbvsSystem(law, 4, StateBarrierParams(), search=search)
    )
    vertices = builder.AddSystem(ConstantVectorSource((s + [0.3, 0.0]).reshape(-1)))
    status = builder.AddSystem(ConstantVectorSource([float(FeatureStatus.PARTIAL)]))
    builder.Connect(vertices.get_output_port(), system.GetInputPort("vertices"))
    builder.Connect(status.get_output_port(), system.GetInputPort("status"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    return system, status, simulator


@pytest.mark.parametrize(
    "code", [FeatureStatus.LOST, FeatureStatus.DEGENERATE], ids=lambda c: c.name
)
def test_a_held_controller_searches_where_it_last_saw_the_target(code):
    search = TargetSearch(SearchConfig(speed=1.5), desired_xy=[0.0, -0.3])
    system, status, simulator = _ibvs_system(search)
    simulator.AdvanceTo(0.06)  # a frame with features: seen at (0.4, -0.05)
    root = simulator.get_mutable_context()
    source = status.GetMyMutableContextFromRoot(root)
    status.get_mutable_source_value(source).set_value([float(code)])
    simulator.AdvanceTo(0.16)
    context = system.GetMyContextFromRoot(simulator.get_context())
    twist = system.GetOutputPort("camera_twist").Eval(context)
    stats = system.GetOutputPort("stats").Eval(context)
    if code == FeatureStatus.LOST:
        direction = np.array([0.4, -0.05]) / np.hypot(0.4, -0.05)
        np.testing.assert_allclose(twist[:2], 1.5 * direction)
        np.testing.assert_array_equal(twist[2:], 0.0)
        assert stats[FALLBACK] == Fallback.SEARCH
    else:  # a degenerate frame is not a lost target: no search
        np.testing.assert_array_equal(twist, 0.0)
        assert stats[FALLBACK] == Fallback.HOVER


def test_without_a_search_a_lost_target_hovers():
    system, status, simulator = _ibvs_system(None)
    source = status.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    status.get_mutable_source_value(source).set_value([float(FeatureStatus.LOST)])
    simulator.AdvanceTo(0.11)
    context = system.GetMyContextFromRoot(simulator.get_context())
    np.testing.assert_array_equal(system.GetOutputPort("camera_twist").Eval(context), 0)
    stats = system.GetOutputPort("stats").Eval(context)
    assert stats[FALLBACK] == Fallback.HOVER


def test_a_start_25_m_inland_finds_the_sea():
    """The drone starts 25 m landward of the desired view, no yaw error:
    no sea in the image. The coastline's search (towards the desired
    view's sea side) brings it into view well within 10 s; hovering never
    would."""
    overrides = [
        "duration: 8.0",
        "initial_lateral_error: 25.0",
        "initial_yaw_error: 0.0",
    ]
    scenario = LoadScenario(data=overrides)
    assert scenario.search.speed > 0
    built = MakeCoastlineTrackingDiagram(scenario, record_video=False)
    result = RunScenario(built, scenario)
    assert result.status[0] == FeatureStatus.LOST
    seen = np.flatnonzero(result.status != FeatureStatus.LOST)
    assert seen.size and result.times[seen[0]] < 8.0
    fallback = result.mpc_stats[: seen[0], FALLBACK]
    assert np.all(fallback[1:] == Fallback.SEARCH)
    # Once found, the sea stays in view.
    assert np.all(result.status[seen[0] :] != FeatureStatus.LOST)
