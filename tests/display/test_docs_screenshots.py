"""scripts/docs_screenshots.py writes the documentation's seven pictures of the demo's view,
each of its size and none blank, the hank screens all held on one frame, and the replay seen
from its free camera."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from tests.conftest import ROOT
from tests.display.browser import chromium

__all__ = ["chromium"]  # the fixture: it skips without the browser, and fails under CI

PICTURES = {"view-single.png": (1280, 720), "view-hank-left.png": (750, 600),
            "view-hank-centre.png": (750, 600), "view-hank-right.png": (750, 600),
            "view-hank-floor.png": (750, 600), "view-replay.png": (1280, 720),
            "console.png": (1280, 720)}


def test_the_script_writes_the_seven_pictures_and_none_is_blank(
        tmp_path: Path, chromium: object) -> None:
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "docs_screenshots.py"),
                           "--out", str(tmp_path)], cwd=ROOT, capture_output=True, text=True,
                          timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(PICTURES)
    for name, size in PICTURES.items():
        image = Image.open(tmp_path / name)
        assert image.size == size, name
        pixels = np.asarray(image.convert("RGB"))
        # Not one flat colour: at least a few distinct colours, well spread.
        assert len(np.unique(pixels.reshape(-1, 3), axis=0)) >= 3, name
        assert pixels.std() > 10, name
    assert "hank: trial" in done.stderr and "single: trial" in done.stderr
    assert "free camera" in done.stderr
    assert "console: trial 2" in done.stderr
