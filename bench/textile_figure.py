"""The picture of docs/textiles.md: every fiber of glove.bcc populated with cotton1, drawn from the front.

Run: ``.venv/bin/python bench/textile_figure.py [--out docs/textile_glove.png] [--jobs 2]``.

The whole textile is streamed through its work units in parallel (as
``yarnfit textile --jobs`` does), nothing is written to disk. Left: the
glove seen along -z, every vertex of every fiber splatted into a depth
buffer (the nearest vertex of a pixel wins, shaded by depth, coloured by
ply). Right: a close-up of the front, the fiber segments inside a small
window drawn as lines, far to near, coloured by ply.
"""

from __future__ import annotations

import argparse
import multiprocessing
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HEIGHT = 1400           # pixels of the overview, along y
WINDOW = (1.6, 1.0)     # close-up width and height, cm
PLY_COLOURS = np.array([[0.93, 0.78, 0.45], [0.80, 0.48, 0.30], [0.55, 0.66, 0.85], [0.60, 0.80, 0.55]])

_PLAN = None
_VIEW = None


def _unit_picture(bounds):
    """Depth-buffer keys of the overview and the close-up's segments for vertices ``bounds``."""
    start, stop = bounds
    plan = _PLAN
    lo, scale, shape, box = _VIEW
    keys = np.zeros(shape[0] * shape[1], np.int64)
    segments = []
    offsets = np.concatenate([[0], np.cumsum(plan.counts)])
    step = 1 << 20
    for a in range(start, stop, step):
        b = min(a + step, stop)
        pts = plan.points(a, b)
        c0 = int(np.searchsorted(offsets, a, side="right")) - 1
        c1 = int(np.searchsorted(offsets, b, side="left"))
        cid = np.repeat(np.arange(c0, c1), np.diff(np.clip(offsets[c0:c1 + 1], a, b)))
        ply = plan.ply[cid].astype(np.int64) % len(PLY_COLOURS)
        col = ((pts[:, 0] - lo[0]) * scale).astype(np.int64)
        row = ((pts[:, 1] - lo[1]) * scale).astype(np.int64)
        depth = np.clip(((pts[:, 2] - lo[2]) * 1e4).astype(np.int64), 0, (1 << 40) - 1)
        ok = (col >= 0) & (col < shape[1]) & (row >= 0) & (row < shape[0])
        np.maximum.at(keys, (row * shape[1] + col)[ok], ((depth << 3) | ply)[ok])
        inside = (pts[:, 0] > box[0]) & (pts[:, 0] < box[1]) & (pts[:, 1] > box[2]) & (pts[:, 1] < box[3])
        seg = inside[:-1] & inside[1:] & (cid[:-1] == cid[1:])
        i = np.flatnonzero(seg)
        segments.append(np.column_stack([pts[i], pts[i + 1], ply[i]]).astype(np.float32))
    return keys, np.concatenate(segments)


def main() -> None:
    global _PLAN, _VIEW
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--curves-file", default=str(ROOT / "tests" / "data" / "glove.bcc"))
    ap.add_argument("--preset", default="cotton1")
    ap.add_argument("--scale", type=float, default=0.5)
    ap.add_argument("--spacing", type=float, default=0.01)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "docs" / "textile_glove.png"))
    args = ap.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    from core.params_io import load_params
    from core.textile import load_centre_curves, plan_textile, split_plan

    t0 = time.perf_counter()
    params, _ = load_params(args.preset)
    centre = load_centre_curves(args.curves_file, args.spacing)
    plan = plan_textile(centre, params, spacing=args.spacing, seed=1, scale=args.scale)
    margin = 0.3
    lo = centre.points.min(axis=0) - margin
    hi = centre.points.max(axis=0) + margin
    scale = HEIGHT / (hi[1] - lo[1])
    shape = (HEIGHT, int(np.ceil((hi[0] - lo[0]) * scale)))
    # the close-up: centred on the nearest centre-curve vertex to the middle of the front
    front = centre.points[centre.points[:, 2] > np.percentile(centre.points[:, 2], 90)]
    mid = front[np.argmin(np.hypot(front[:, 0], front[:, 1] - 0.25 * (hi[1] + lo[1])))]
    box = (mid[0] - WINDOW[0] / 2, mid[0] + WINDOW[0] / 2, mid[1] - WINDOW[1] / 2, mid[1] + WINDOW[1] / 2)
    _PLAN, _VIEW = plan, (lo, scale, shape, box)
    ranges = [(u.start, u.stop) for u in split_plan(plan, 8_000_000)]
    keys = np.zeros(shape[0] * shape[1], np.int64)
    segments = []
    with multiprocessing.get_context("fork").Pool(args.jobs) as pool:
        for k, seg in pool.imap(_unit_picture, ranges):
            np.maximum(keys, k, out=keys)
            segments.append(seg)
    segments = np.concatenate(segments)
    print(f"{plan.n_points} vertices of {len(plan)} fibers on {len(centre)} curves drawn in "
          f"{time.perf_counter() - t0:.0f} s; {len(segments)} segments in the close-up")

    hit = keys > 0
    depth = (keys >> 3) / 1e4 + lo[2]
    shade = np.where(hit, 0.35 + 0.65 * (depth - lo[2]) / (hi[2] - lo[2]), 0.0)
    image = np.full((len(keys), 3), 0.08)
    image[hit] = PLY_COLOURS[keys[hit] & 7] * shade[hit, None]
    image = image.reshape(shape[0], shape[1], 3)[::-1]

    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 7.2), gridspec_kw={"width_ratios": [0.9, 1.3]},
                                      facecolor="#15171b")
    left.imshow(image, extent=(lo[0], hi[0], lo[1], hi[1]), interpolation="antialiased")
    left.add_patch(plt.Rectangle((box[0], box[2]), WINDOW[0], WINDOW[1], fill=False, ec="white", lw=0.8))
    order = np.argsort(segments[:, 2] + segments[:, 5])
    seg = segments[order]
    z = 0.5 * (seg[:, 2] + seg[:, 5])
    light = 0.35 + 0.65 * (z - z.min()) / max(np.ptp(z), 1e-9)
    lines = LineCollection(seg[:, [0, 1, 3, 4]].reshape(-1, 2, 2),
                           colors=PLY_COLOURS[seg[:, 6].astype(int)] * light[:, None], linewidths=0.35)
    right.add_collection(lines)
    right.set_xlim(box[0], box[1])
    right.set_ylim(box[2], box[3])
    right.set_aspect("equal")
    for ax, title in ((left, f"glove.bcc: {len(centre)} yarns, {plan.n_points / 1e6:.0f} M vertices"),
                      (right, f"close-up, {WINDOW[0]:g} x {WINDOW[1]:g} cm (cotton1, scale {args.scale:g})")):
        ax.set_title(title, color="white", fontsize=11)
        ax.set_facecolor("#15171b")
        ax.tick_params(colors="#999999", labelsize=8)
        for side in ax.spines.values():
            side.set_color("#555555")
    left.set_xlabel("x (cm)", color="#999999")
    right.set_xlabel("x (cm)", color="#999999")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110, facecolor=fig.get_facecolor())
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
