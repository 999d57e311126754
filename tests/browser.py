"""Headless Chromium screenshots of saved pages, for the replay tests."""

from __future__ import annotations

import contextlib
import os
import pathlib
import shutil
import signal
import subprocess
import tempfile
import time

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


def screenshot(html: pathlib.Path, size=(500, 350), budget_ms=3000) -> np.ndarray:
    """Renders ``html`` in headless Chromium; returns the RGB screenshot.

    Chromium may write its screenshot and then not exit; the screenshot is
    taken once its file has stopped growing, and the browser is stopped.
    On a loaded machine the software WebGL of a large window, or a long
    virtual-time budget, can keep a replay from ever being drawn: hence the
    small default window and budget.
    """
    executable = chromium()
    if executable is None:
        raise RuntimeError("chromium is not installed")
    # Chromium's helper processes may still write into the profile as it
    # exits; what is left there does not matter.
    with tempfile.TemporaryDirectory(ignore_cleanup_errors=True) as profile:
        png = pathlib.Path(profile) / "shot.png"
        command = [
            executable, "--headless", "--no-sandbox", "--disable-gpu",
            "--disable-dev-shm-usage", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--no-first-run",
            "--enable-unsafe-swiftshader", f"--user-data-dir={profile}/user",
            f"--window-size={size[0]},{size[1]}",
            f"--virtual-time-budget={budget_ms}",
            f"--screenshot={png}", pathlib.Path(html).resolve().as_uri(),
        ]  # fmt: skip
        # Now and then headless Chromium hangs before it draws anything; a
        # fresh browser is then tried, up to three in all.
        for _ in range(3):
            browser = subprocess.Popen(
                command,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
            try:
                if _wait_for_file(browser, png, timeout=90.0):
                    break
            finally:
                # The browser and its helper processes.
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(browser.pid, signal.SIGKILL)
                browser.wait()
        image = cv2.imread(str(png))
    if image is None:
        raise RuntimeError(f"chromium wrote no screenshot of {html}")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def _wait_for_file(process: subprocess.Popen, path: pathlib.Path, timeout: float):
    """Waits until ``process`` exits or ``path`` has kept one size for a
    second; False if neither happened within ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    last_size = -1
    while time.monotonic() < deadline:
        if process.poll() is not None:
            return True
        size = path.stat().st_size if path.exists() else -1
        if size > 0 and size == last_size:
            return True
        last_size = size
        time.sleep(1.0)
    return False
