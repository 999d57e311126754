"""The camera-view video: H.264 a browser plays, streamed, drawn right."""

import pathlib
import subprocess
import tempfile

import av
import numpy as np
import pytest
from browser import chromium
from conftest import random_polygon

from diagrams.deformable import MakeDeformableTargetDiagram
from diagrams.scenario_io import LoadScenario
from diagrams.scenarios import DeformableTargetScenario
from diagrams.simulation import RunScenario
from model.polygon import polygon_state
from systems.camera_view_recorder import desired_polygon


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    scenario = LoadScenario(
        data="duration: 1.5", scenario_type=DeformableTargetScenario
    )
    built = MakeDeformableTargetDiagram(scenario, record_video=True)
    path = tmp_path_factory.mktemp("video") / "camera_view.mp4"
    built.recorder.SetDesiredState(built.x_desired)
    built.recorder.StartStream(path)
    RunScenario(built, scenario, progress=False)
    count = built.recorder.FinishStream()
    return scenario, built.recorder, path, count


def test_video_is_h264_at_half_the_camera_size_and_the_video_rate(video):
    scenario, recorder, path, count = video
    period = scenario.visualization.video_period
    # One frame a period from t = period (the last may fall just after the
    # end, by rounding of the event times).
    assert count == len(recorder.frame_log)
    assert abs(count - scenario.duration / period) <= 1
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264"
        intrinsics = scenario.camera.intrinsics
        assert (stream.width, stream.height) == (
            intrinsics.width // 2,
            intrinsics.height // 2,
        )
        assert float(stream.average_rate) == pytest.approx(1 / period)
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
    assert len(frames) == count
    # The last frame decoded is the last drawn, up to the compression (its
    # 4:2:0 chroma blurs the flat colours' edges by a few levels).
    difference = frames[-1].astype(float) - recorder.last_frame.astype(float)
    assert np.mean(np.abs(difference)) < 5.0


def test_first_frame_shows_the_target_the_extractor_found(video):
    """At t = 0 the extractor has not updated: the first frame is one
    period later, with the target in view."""
    scenario, recorder, _, _ = video
    time, status = recorder.frame_log[0]
    assert time == pytest.approx(scenario.visualization.video_period)
    assert status.has_features


def test_desired_polygon_has_the_desired_state(rng):
    s = random_polygon(rng, 7)
    x_desired = np.array([0.1, -0.05, np.log(0.3), np.tan(0.4)])
    np.testing.assert_allclose(polygon_state(desired_polygon(s, x_desired)), x_desired)


@pytest.mark.skipif(chromium() is None, reason="needs chromium (.ci/run installs it)")
def test_video_plays_in_chromium(video):
    _, _, path, _ = video
    page = path.with_name("play.html")
    page.write_text(
        "<html><head><title>pending</title></head><body>"
        f'<video id="v" src="{path.name}" preload="metadata" muted></video><script>'
        "const v = document.getElementById('v');"
        "v.onloadedmetadata = () => { document.title = 'duration=' + v.duration; };"
        "v.onerror = () => { document.title = 'error=' + v.error.code; };"
        "</script></body></html>"
    )
    with tempfile.TemporaryDirectory(ignore_cleanup_errors=True) as profile:
        run = subprocess.run(
            [
                chromium(), "--headless", "--no-sandbox", "--disable-gpu",
                "--disable-background-networking", "--no-first-run",
                "--allow-file-access-from-files", f"--user-data-dir={profile}",
                "--virtual-time-budget=5000", "--dump-dom",
                pathlib.Path(page).resolve().as_uri(),
            ],
            capture_output=True, text=True, timeout=120, check=True,
        )  # fmt: skip
    title = run.stdout.split("<title>")[1].split("</title>")[0]
    assert title.startswith("duration="), title
    assert float(title.removeprefix("duration=")) > 1.0
