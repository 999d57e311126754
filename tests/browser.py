"""Headless Chromium screenshots of saved pages, for the replay tests."""

from __future__ import annotations

import pathlib
import shutil
import subprocess
import tempfile

import cv2
import numpy as np

__all__ = ["chromium", "screenshot"]


def chromium() -> str | None:
    """The Chromium executable, or None if it is not installed."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def screenshot(html: pathlib.Path, size=(1000, 700), budget_ms=15000) -> np.ndarray:
    """Renders ``html`` in headless Chromium; returns the RGB screenshot."""
    executable = chromium()
    if executable is None:
        raise RuntimeError("chromium is not installed")
    # Chromium's helper processes may still write into the profile as it
    # exits; what is left there does not matter.
    with tempfile.TemporaryDirectory(ignore_cleanup_errors=True) as profile:
        png = pathlib.Path(profile) / "shot.png"
        subprocess.run(
            [
                executable, "--headless", "--no-sandbox", "--disable-gpu",
                "--disable-background-networking", "--disable-component-update",
                "--disable-sync", "--no-first-run", "--enable-unsafe-swiftshader",
                f"--user-data-dir={profile}/user",
                f"--window-size={size[0]},{size[1]}",
                f"--virtual-time-budget={budget_ms}",
                f"--screenshot={png}", pathlib.Path(html).resolve().as_uri(),
            ],
            check=True, capture_output=True, timeout=120,
        )  # fmt: skip
        image = cv2.imread(str(png))
    if image is None:
        raise RuntimeError(f"chromium wrote no screenshot of {html}")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
