"""Fixtures: a small synthetic world run through the real programs once per session.

mmm-synth (100 frames, 320x240, MJPEG) -> mmm-mapper (BOXES_GT boxes) -> MMM_EDGES log
-> mmm-segment -> map; mmm-localize on the same run -> MMM_LOC log. The programs come from
$MMM_BIN_DIR (ctest sets it; a missing one fails) or build/bin (a missing one skips, saying
so)."""

import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def bin_dir():
    return pathlib.Path(os.environ.get("MMM_BIN_DIR", ROOT / "build" / "bin"))


def program(name):
    p = bin_dir() / name
    if not os.access(p, os.X_OK):
        if "MMM_BIN_DIR" in os.environ:  # ctest names the build: a missing program fails
            pytest.fail("%s not built" % p)
        pytest.skip("%s not built (set MMM_BIN_DIR or build into build/)" % p)
    return str(p)


def run(args, **kw):
    r = subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)
    if r.returncode != 0:
        raise AssertionError("%s exited %d: %s" % (args[0], r.returncode, r.stderr[-2000:]))
    return r


class World:
    pass


@pytest.fixture(scope="session")
def world(tmp_path_factory):
    d = tmp_path_factory.mktemp("world")
    w = World()
    w.dir = d
    w.run_log, w.edges_log = d / "run.lcmlog", d / "edges.lcmlog"
    w.map, w.loc_log = d / "map.mmmmap", d / "loc.lcmlog"
    run([program("mmm-synth"), "--frames", "100", "--width", "320", "--height", "240",
         "--seed", "1", "--speed-mps", "1", "--jpeg", "90", "-q", "-o", str(w.run_log)])
    r = run([program("mmm-mapper"), "--lcm-url", "file://%s?speed=0" % w.run_log,
             "--out-url", "file://%s?mode=w" % w.edges_log, "--detector", "lcm",
             "--boxes-channel", "BOXES_GT", "-q"])
    w.mapper = json.loads(r.stdout)
    # small boxes train too (--train-min-px 30), so a 10 m route gives classes and descriptors
    r = run([program("mmm-segment"), "--edges", str(w.edges_log), "--camera", str(w.run_log),
             "-o", str(w.map), "--no-baselines", "--train-min-px", "30", "--max-ri", "1", "--bg-desc", "256", "-q"])
    w.segment = json.loads(r.stdout)
    r = run([program("mmm-localize"), "--map", str(w.map),
             "--lcm-url", "file://%s?speed=0" % w.run_log,
             "--out-url", "file://%s?mode=w" % w.loc_log, "-q"])
    w.localize = json.loads(r.stdout)
    return w
