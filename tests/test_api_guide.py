"""The committed API guide is what ``diagrams.api_guide`` writes.

When a test here fails after a change to a system's ports or a factory's
signature, rerun ``python -m diagrams.api_guide`` from the repository's
root and commit ``docs/``.
"""

import pathlib
import re
import shutil
import xml.etree.ElementTree as ElementTree

import pytest

from diagrams.api_guide import (
    EXAMPLE_SYSTEMS,
    api_markdown,
    describe_system,
    discover_systems,
    main,
)
from diagrams.coastline import MakeCoastlineTrackingDiagram
from diagrams.scenarios import CoastlineTrackingScenario
from systems.camera import DownwardCamera
from systems.feature_extractor import ContourFeatureExtractor
from systems.quadrotor_plant import QuadrotorPlant
from systems.vs_nmpc import VisualServoMpcSystem

ROOT = pathlib.Path(__file__).resolve().parents[1]
RERUN = (
    "docs/ is out of date: run `python -m diagrams.api_guide` from the "
    "repository's root and commit docs/"
)


@pytest.fixture(scope="module")
def guide() -> str:
    return api_markdown()


def test_the_committed_guide_is_up_to_date(guide):
    assert (ROOT / "docs" / "api.md").read_text() == guide, RERUN


def test_the_guide_lists_every_system_and_factory(guide):
    found = discover_systems()
    assert set(found) == set(EXAMPLE_SYSTEMS)
    for path in found:
        assert f"### `{path}`" in guide
    for name in (
        "MakeCoastlineTrackingDiagram",
        "MakeDeformableTargetDiagram",
        "AddSensingAndControl",
        "BuildClosedLoopDiagram",
        "LoadScenario",
        "RunScenario",
    ):
        assert re.search(rf"### `diagrams\.\w+\.{name}`", guide), name
    factories = guide.split("## Diagram factories")[1].split("## Scenarios")[0]
    assert "MakeCoastlineTrackingDiagram(\n    scenario: Coastline" in factories
    assert "    meshcat: Meshcat | None = None,\n    *,\n" in factories


def _ports(path, cls):
    return {port.name: port for port in describe_system(path, cls).ports}


def test_sizes_grow_with_the_vertex_and_contour_counts():
    extractor = _ports(
        "systems.feature_extractor.ContourFeatureExtractor", ContourFeatureExtractor
    )
    assert extractor["vertices"].size == "2N"
    assert extractor["vertex_kinds"].size == "N"
    assert extractor["state"].size == "4"
    camera = _ports("systems.camera.DownwardCamera", DownwardCamera)
    assert camera["contour_W"].size == "3M"
    assert camera["X_WB"].size == "abstract `RigidTransform`"
    assert camera["color_image"].size == "abstract `ImageRgba8U`"
    assert camera["contour_W"].accessor == "get_contour_input_port"


def test_units_and_optional_ports_come_from_the_docstrings():
    plant = _ports("systems.quadrotor_plant.QuadrotorPlant", QuadrotorPlant)
    assert plant["disturbance_force_W"].units == "N"
    assert plant["disturbance_force_W"].optional
    assert not plant["propeller_force"].optional
    nmpc = _ports("systems.vs_nmpc.VisualServoMpcSystem", VisualServoMpcSystem)
    assert nmpc["camera_twist"].units == "m/s, rad/s"  # from its base class
    assert nmpc["target_motion"].units == "1/s"
    assert nmpc["depth"].units == "m"
    assert nmpc["vertices"].units == ""
    assert {name for name, port in nmpc.items() if port.optional} == {
        "state",
        "status",
        "target_motion",
        "vertex_kinds",
        "vertex_tangents",
        "measured_twist",
        "feed_forward",
    }


def test_a_system_the_guide_cannot_build_is_named():
    with pytest.raises(KeyError, match=r"systems\.new\.NewSystem.*EXAMPLE_SYSTEMS"):
        describe_system("systems.new.NewSystem", VisualServoMpcSystem)


@pytest.mark.skipif(shutil.which("dot") is None, reason="needs Graphviz's dot")
def test_main_writes_the_guide_and_the_coastline_picture(tmp_path, guide):
    assert main(["--docs", str(tmp_path)]) == 0
    assert (tmp_path / "api.md").read_text() == guide
    svg = (tmp_path / "coastline_diagram.svg").read_text()
    assert ElementTree.fromstring(svg).tag.endswith("svg")
    # Graphviz's ids change from run to run: compare what is drawn.
    built = MakeCoastlineTrackingDiagram(
        CoastlineTrackingScenario(), record_video=False
    )
    systems = {system.get_name() for system in built.diagram.GetSystems()}
    drawn = set(re.findall(r"name=(\w+)", svg)) - {built.diagram.get_name()}
    assert drawn == systems
    committed = (ROOT / "docs" / "coastline_diagram.svg").read_text()
    assert set(re.findall(r"name=(\w+)", committed)) == set(
        re.findall(r"name=(\w+)", svg)
    ), RERUN
