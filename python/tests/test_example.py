"""The example script (python/examples/plot_tracks.py) writes its PNG."""

import pathlib
import subprocess
import sys

import pytest

EXAMPLE = pathlib.Path(__file__).resolve().parents[1] / "examples" / "plot_tracks.py"


def test_plot_tracks_png(world, tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "tracks.png"
    r = subprocess.run([sys.executable, str(EXAMPLE), "--edges", str(world.edges_log),
                        "--camera", str(world.run_log), "--panels", "4", "-o", str(out)],
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert r.returncode == 0, r.stderr
    assert "4 of 100 frames" in r.stderr
    import matplotlib.image
    img = matplotlib.image.imread(str(out))
    assert img.shape[0] > 200 and img.shape[1] > 400
    assert img[..., :3].std() > 0.05  # not a blank figure


def test_plot_tracks_unknown_frame(world, tmp_path):
    r = subprocess.run([sys.executable, str(EXAMPLE), "--edges", str(world.edges_log),
                        "--frames", "5,1000", "-o", str(tmp_path / "x.png")],
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert r.returncode == 2 and "no frame" in r.stderr
