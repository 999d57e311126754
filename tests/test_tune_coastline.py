"""The coastline tuning study's calibration ranking (examples/tune_coastline.py)."""

import importlib.util
import pathlib

import numpy as np
import pandas as pd
import pytest

EXAMPLE = pathlib.Path(__file__).parents[1] / "examples" / "tune_coastline.py"


def _tuning_module():
    spec = importlib.util.spec_from_file_location("tune_coastline", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_calibration_ranks_by_the_mean_of_the_three_conditions(tmp_path, monkeypatch):
    tune = _tuning_module()
    grid = list(tune.candidates())[:2]  # two candidates keep the test short
    monkeypatch.setattr(tune, "candidates", lambda: iter(grid))
    argv = ["--seeds", "0", "--duration", "1.0", "--calibration"]
    argv += ["--processes", "1", "--output-dir", str(tmp_path)]
    assert tune.main(argv) == 0
    table = pd.read_csv(tmp_path / "tuning.csv")
    assert sorted(table["candidate"]) == sorted(name for name, _ in grid)
    assert table["score"].is_monotonic_increasing  # best first
    conditions = ["nominal score", "score, focal -10 %", "score, focal +10 %"]
    for _, row in table.iterrows():
        assert row["runs"] == 1
        assert row["score"] == pytest.approx(np.mean([row[c] for c in conditions]))
    # The focal-length errors act: a condition's score differs from nominal.
    assert (table["score, focal -10 %"] != table["nominal score"]).any()
    assert "| candidate | score |" in (tmp_path / "tuning.md").read_text()
    assert "u, focal +10 %" in (tmp_path / "tuning.md").read_text()
