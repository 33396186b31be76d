"""Headless Chromium for the browser tests of the 3D view (stack notes: SwiftShader flags)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

CHROMIUM = next(
    (p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None
)


def run_chromium(
    page: Path, profile: Path, *options: str, needed_for: str
) -> subprocess.CompletedProcess[str]:
    """Open ``page`` in headless Chromium with ``options`` (``--screenshot=...``,
    ``--dump-dom`` ...) and a fresh ``profile`` folder; skips the test without Chromium."""
    if CHROMIUM is None:
        pytest.skip(
            f"headless Chromium is needed to {needed_for}: "
            "install it with `apt-get install chromium` (Debian/Ubuntu)"
        )
    args = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={profile}",
        *options,
        page.resolve().as_uri(),
    ]
    return subprocess.run(args, capture_output=True, text=True, timeout=180)
