"""The fault matrix example: its levels load, a quick run writes the promised
CSV and a re-run resumes."""

import csv
import math
import subprocess
import sys

from conftest import EXAMPLES, load_example

from diagrams.scenario_io import LoadScenario, overrides_to_yaml

EXAMPLE = EXAMPLES / "fault_matrix.py"
PROMISED = [
    "fault", "level", "seed", "completed", "success", "fov_violations",
    "mean_u", "mean_v", "mean_area", "mean_angle", "hovers", "reacquire_time",
]  # fmt: skip


def test_every_level_is_a_valid_scenario_that_differs_from_the_nominal():
    matrix = load_example("fault_matrix")
    levels = matrix.fault_levels(20.0, [0.0, 1.0])
    assert all(len(options) == 3 for name, options in levels.items() if name != "none")
    nominal = matrix.scenario_hash(LoadScenario())
    hashes = set()
    for options in levels.values():
        for _, overrides in options:
            scenario = LoadScenario(data=overrides_to_yaml(overrides))
            hashes.add(matrix.scenario_hash(scenario))
    assert nominal in hashes
    assert len(hashes) == sum(len(options) for options in levels.values())


def _run(*args):
    return subprocess.run(
        [sys.executable, str(EXAMPLE), *args],
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )


def test_quick_matrix_writes_the_csv_and_resumes(tmp_path):
    args = (
        "--quick", "--duration", "0.6", "--output-dir", str(tmp_path),
        "--faults", "none", "blank_frames", "occlusion", "solver_exceptions",
    )  # fmt: skip
    _run(*args)
    with (tmp_path / "fault_matrix.csv").open(newline="") as file:
        reader = csv.DictReader(file)
        rows = {row["fault"]: row for row in reader}
    assert reader.fieldnames[: len(PROMISED)] == PROMISED
    # The middle level of each fault, one seed.
    assert set(rows) == {"none", "blank_frames", "occlusion", "solver_exceptions"}
    assert rows["blank_frames"]["level"] == "30%"
    for row in rows.values():
        assert row["seed"] == "0"
        assert row["completed"] == "True" and not row["error"], row
        assert row["fov_violations"] == "0"
        assert row["success"] in ("True", "False")
    assert math.isfinite(float(rows["none"]["mean_u"]))
    assert float(rows["solver_exceptions"]["failed_solves"]) > 0
    # Blank frames end in bursts: their reacquisition is measured.
    assert float(rows["blank_frames"]["reacquire_time"]) >= 0.0
    # The 2 s occlusion from 0.18 s outlasts the run: no error in the last
    # third, no reacquisition (empty cells).
    occlusion = rows["occlusion"]
    assert occlusion["mean_u"] == "" and occlusion["reacquire_time"] == ""
    assert float(occlusion["valid_fraction"]) < 0.5
    # Features lost, the controller searches towards the last sighting.
    assert float(occlusion["searches"]) > 0
    assert (tmp_path / "fault_matrix.png").stat().st_size > 0
    again = _run(*args)
    assert again.stdout.startswith("0 runs of 0.6 s to do (4 done)")
