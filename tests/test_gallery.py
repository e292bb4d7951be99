"""The gallery's scripts (examples/gallery) run as a user runs them and draw their figures."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "examples" / "gallery").glob("*.py"))


def test_every_gallery_script_has_its_figure_on_the_examples_page():
    page = (ROOT / "docs" / "examples.md").read_text()
    assert SCRIPTS
    for script in SCRIPTS:
        assert f"examples/gallery/{script.name}" in page, script.name
        assert f"figures/gallery/{script.stem}.png" in page, script.stem
        assert (ROOT / "docs" / "figures" / "gallery" / f"{script.stem}.png").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_gallery_script_runs_and_draws(script, tmp_path):
    done = subprocess.run([sys.executable, str(script), str(tmp_path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300,
                          env={"MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr[-2000:]
    png = tmp_path / f"{script.stem}.png"
    assert f"wrote {png}" in done.stdout
    image = mpimg.imread(png)
    assert image.shape[0] > 300 and image.shape[1] > 500
    assert np.ptp(image[..., :3]) > 0.5           # something is drawn, not a blank canvas
