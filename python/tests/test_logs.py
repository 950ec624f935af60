"""The log readers on the fixture world's MMM_EDGES, MMM_STATUS and MMM_LOC logs."""

import lcm
import numpy as np
import pytest

import mmm
from mmm_msg import edges_t, status_t


def test_edges_arrays(world):
    e = mmm.read_edges(world.edges_log)
    fr, bx, ed = e["frames"], e["boxes"], e["edges"]
    assert len(fr) == world.mapper["frames"] == 100
    assert len(bx) == world.mapper["boxes"] == fr["nboxes"].sum()
    assert len(ed) == world.mapper["edges"] == fr["nedges"].sum()
    assert np.array_equal(fr["frame_index"], np.arange(100))
    assert np.all(np.diff(fr["utime"]) == 100000)  # 10 fps
    assert np.all(fr["width_px"] == 320) and np.all(fr["height_px"] == 240)
    assert np.all(fr["pose_valid"] == 1) and np.all(np.diff(fr["s_m"]) > 0)
    assert np.all(np.diff(bx["frame"]) >= 0) and np.all(np.diff(ed["frame"]) >= 0)
    assert np.all(bx["w_px"] > 0) and np.all(bx["h_px"] > 0)
    assert np.all((ed["weight"] > 0) & (ed["weight"] <= 1))
    # every edge's point lies inside (borders included) the box it names
    first = np.concatenate(([0], np.cumsum(fr["nboxes"])))[:-1]
    assert np.all(ed["box_index"] < fr["nboxes"][ed["frame"]])
    b = bx[first[ed["frame"]] + ed["box_index"]]
    assert np.all(b["frame"] == ed["frame"])
    eps = 1e-3
    assert np.all((ed["x_px"] >= b["x_px"] - eps) & (ed["x_px"] <= b["x_px"] + b["w_px"] + eps))
    assert np.all((ed["y_px"] >= b["y_px"] - eps) & (ed["y_px"] <= b["y_px"] + b["h_px"] + eps))


def test_status_arrays(world):
    s = mmm.read_status(world.edges_log, node="mmm-mapper")
    n = len(s["utime"])
    assert n >= 5 and set(s["node"]) == {"mmm-mapper"}
    assert np.all(np.diff(s["seq"]) == 1)
    fin = s["counters"]["frames_in"]
    assert np.all(np.diff(fin) >= 0) and fin[-1] == world.mapper["counters"]["frames_in"]
    for k, v in world.mapper["counters"].items():
        if k in s["counters"]:
            assert s["counters"][k][-1] == v, k
    assert "klt" in s["stage_ms"] and s["stage_ms"]["klt"].shape == (n,)
    assert len(mmm.read_status(world.edges_log, node="mmm-localize")["utime"]) == 0
    loc = mmm.read_status(world.loc_log)
    assert set(loc["node"]) == {"mmm-localize"}
    assert loc["counters"]["frames_in"][-1] == world.localize["frames_in"]


def test_loc_arrays(world):
    l = mmm.read_loc(world.loc_log)
    u, h = l["updates"], l["hyps"]
    assert len(u) == world.localize["loc_published"] > 0
    assert len(h) == u["nhyps"].sum() > 0
    assert np.all(np.diff(u["seq"]) == 1)
    for i in range(len(u)):  # ranked best first, ranks 0..n-1
        hi = h[h["update"] == i]
        assert np.array_equal(hi["rank"], np.arange(len(hi)))
        assert np.all(np.diff(hi["score"]) <= 0)
        if len(hi):
            assert l["best_s_m"][i] == hi["s_m"][0]
    route = mmm.read_map(world.map)["route_length_m"]
    ok = ~np.isnan(l["best_s_m"])
    assert np.all((l["best_s_m"][ok] >= -1e-9) & (l["best_s_m"][ok] <= route + 1e-9))


def test_wrong_type_on_channel_is_an_error(tmp_path):
    path = tmp_path / "bad.lcmlog"
    log = lcm.EventLog(str(path), "w", overwrite=True)
    s = status_t()
    s.node = "x"
    log.write_event(1, "MMM_EDGES", s.encode())  # a status_t where edges_t belongs
    log.close()
    with pytest.raises(mmm.LogError, match=r"event 0 \(channel MMM_EDGES\): not a edges_t"):
        mmm.read_edges(path)
    assert len(mmm.read_status(path, channel="MMM_EDGES")["utime"]) == 1


def test_messages_roundtrip(tmp_path):
    path = tmp_path / "one.lcmlog"
    m = edges_t()
    m.utime, m.frame_index, m.nboxes, m.nedges = 7, 3, 0, 0
    log = lcm.EventLog(str(path), "w", overwrite=True)
    log.write_event(42, "MMM_EDGES", m.encode())
    log.close()
    got = list(mmm.messages(path, "MMM_EDGES", edges_t))
    assert len(got) == 1 and got[0][0] == 42 and got[0][1].frame_index == 3
    e = mmm.read_edges(path)
    assert e["frames"]["log_utime"][0] == 42 and len(e["boxes"]) == 0
