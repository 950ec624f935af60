#!/usr/bin/env python3
"""Plot the mapper's tracks and boxes per frame from an MMM_EDGES log, to a PNG.

    python3 python/examples/plot_tracks.py --edges edges.lcmlog [--camera run.lcmlog] -o tracks.png

One panel per chosen frame: the frame's detection boxes (colour = class id), and for each track
with an edge in that frame its point and its trail over the previous --trail frames (colour =
track id). With --camera, the frame's CAMERA image (MJPEG, PNG, gray, RGB or BGR) is drawn
underneath. The panel title gives the frame index, the frame's time since the first frame, and
the live-track, box and edge counts the mapper published. Frames: --frames I,J,K, or --panels N
spread evenly over the log (default 6).
"""

import argparse
import io
import pathlib
import sys

import numpy as np

try:
    import mmm
except ImportError:  # run from a checkout without pip install: the package is in python/
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
    import mmm
from mmm_msg import image_t


def camera_images(path, utimes, channel="CAMERA"):
    """{utime: HxWx3 or HxW uint8 array} for the CAMERA frames whose utime is in utimes."""
    want, out = set(int(u) for u in utimes), {}
    for _, m in mmm.messages(path, channel, image_t):
        if m.utime not in want:
            continue
        data = bytes(m.data)
        if m.pixelformat in (image_t.PIXEL_FORMAT_MJPEG, image_t.PIXEL_FORMAT_PNG):
            from PIL import Image  # matplotlib's own dependency
            out[m.utime] = np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))
        else:
            ch = {image_t.PIXEL_FORMAT_GRAY: 1, image_t.PIXEL_FORMAT_RGB: 3,
                  image_t.PIXEL_FORMAT_BGR: 3}.get(m.pixelformat)
            if ch is None:
                continue
            a = np.frombuffer(data, np.uint8)[: m.row_stride * m.height]
            a = a.reshape(m.height, m.row_stride)[:, : m.width * ch].reshape(m.height, m.width, ch)
            if m.pixelformat == image_t.PIXEL_FORMAT_BGR:
                a = a[:, :, ::-1]
            out[m.utime] = a[:, :, 0] if ch == 1 else a
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--edges", required=True, help="log with MMM_EDGES (mmm-mapper --out-url)")
    ap.add_argument("--camera", help="log with the CAMERA frames (the mapper's input)")
    ap.add_argument("-o", "--output", required=True, help="PNG to write")
    ap.add_argument("--frames", help="comma-separated frame indices (frame_index)")
    ap.add_argument("--panels", type=int, default=6, help="frames spread over the log (6)")
    ap.add_argument("--trail", type=int, default=10, help="trail length in frames (10)")
    ap.add_argument("--channel", default="MMM_EDGES")
    a = ap.parse_args(argv)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Rectangle

    e = mmm.read_edges(a.edges, a.channel)
    fr, bx, ed = e["frames"], e["boxes"], e["edges"]
    if len(fr) == 0:
        print("plot_tracks: error: %s: no %s messages" % (a.edges, a.channel), file=sys.stderr)
        return 1
    if a.frames:
        idx = {int(v): i for i, v in enumerate(fr["frame_index"])}
        try:
            rows = [idx[int(s)] for s in a.frames.split(",")]
        except (KeyError, ValueError) as err:
            print("plot_tracks: error: --frames: no frame %s in %s" % (err, a.edges),
                  file=sys.stderr)
            return 2
    else:
        rows = sorted(set(np.linspace(0, len(fr) - 1, max(1, a.panels)).round().astype(int)))
    imgs = camera_images(a.camera, fr["utime"][rows]) if a.camera else {}

    ncol = min(3, len(rows))
    nrow = (len(rows) + ncol - 1) // ncol
    w, h = int(fr["width_px"][0]), int(fr["height_px"][0])
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 4.6 * nrow * h / w + 0.5),
                             squeeze=False)
    cmap_track, cmap_class = plt.get_cmap("hsv"), plt.get_cmap("tab10")
    t0 = fr["utime"][0]
    for ax, r in zip(axes.flat, rows):
        f = fr[r]
        img = imgs.get(int(f["utime"]))
        if img is not None:
            ax.imshow(img, cmap="gray" if img.ndim == 2 else None, alpha=0.75)
        for b in bx[bx["frame"] == r]:
            c = cmap_class(int(b["class_id"]) % 10)
            ax.add_patch(Rectangle((b["x_px"], b["y_px"]), b["w_px"], b["h_px"], fill=False,
                                   lw=1.2, ec=c))
        now = ed[ed["frame"] == r]
        past = ed[(ed["frame"] > r - a.trail) & (ed["frame"] <= r)]
        past = past[np.isin(past["track_id"], now["track_id"])]
        # one point per track and frame (a track inside two boxes has two edges), by track
        _, first = np.unique(past[["track_id", "frame"]], return_index=True)
        past = past[first]
        tids, start = np.unique(past["track_id"], return_index=True)
        xy = np.stack([past["x_px"], past["y_px"]], axis=1)
        trails = np.split(xy, start[1:])
        cols = cmap_track((tids * 0.61803) % 1.0)
        ax.add_collection(LineCollection(trails, colors=cols, linewidths=0.8))
        heads = np.array([t[-1] for t in trails]).reshape(-1, 2)
        ax.scatter(heads[:, 0], heads[:, 1], s=3, c=cols, linewidths=0)
        ax.set_xlim(0, w)
        ax.set_ylim(h, 0)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title("frame %d  t=%.1f s\n%d live tracks, %d boxes, %d edges"
                     % (f["frame_index"], (f["utime"] - t0) / 1e6, f["ntracks_live"],
                        f["nboxes"], f["nedges"]), fontsize=8)
    for ax in list(axes.flat)[len(rows):]:
        ax.axis("off")
    fig.suptitle("%s: mmm-mapper tracks (trail %d frames) and boxes" % (a.edges, a.trail),
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(a.output, dpi=110)
    print("plot_tracks: %d of %d frames -> %s" % (len(rows), len(fr), a.output), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
