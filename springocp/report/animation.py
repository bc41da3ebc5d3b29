"""A stick figure of a robot's motion: an animated GIF and a still "strobe" picture.

The figure is read from the Pinocchio model: ``pinocchio.forwardKinematics`` gives every joint's
placement ``data.oMi`` (the world origin is joint 0), ``pinocchio.updateFramePlacements`` the operational
frames' ``data.oMf``. Each joint is drawn as a dot joined to its parent joint (``model.parents``), each
operational frame (a tool, an end effector) joined to its parent joint. The picture is the projection on
the coordinate plane (xy, xz or yz) in which the points move most (the largest summed variance over
time), so the axes stay in metres of the world frame; the path of the traced frame (the first frame stop's,
else the last operational frame) is drawn.

Cheap by construction: at most :data:`MAX_FRAMES` frames (40) at :data:`DPI` (60 dpi), blitted on the
Agg canvas and encoded by Pillow (:func:`write_gif`); the cost does not grow with the number of samples,
only (slightly) with the number of joints: one polyline per frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: frames of the GIF (the motion is resampled to this many instants)
MAX_FRAMES = 40
#: resolution of the GIF
DPI = 60
#: poses overlaid in the strobe picture
STROBE_POSES = 8
_PLANES = {"xz": (0, 2), "yz": (1, 2), "xy": (0, 1)}


@dataclass
class Skeleton:
    """Point positions over time and how they connect."""

    t: np.ndarray  # (n_t,)
    points: np.ndarray  # (n_t, n_points, 3), world frame [m]
    segments: list[tuple[int, int]]  # pairs of point indices
    names: list[str]  # per point: "world", joint names, frame names
    traced: int  # index of the point whose path is drawn

    def plane(self) -> str:
        """The coordinate plane of largest motion (xz preferred on ties: gravity usually lies in it)."""
        var = self.points.var(axis=0).sum(axis=0)  # per coordinate, summed over points
        scores = {name: var[i] + var[j] for name, (i, j) in _PLANES.items()}
        best = max(scores.values())
        for name in ("xz", "yz", "xy"):
            if scores[name] >= best * (1 - 1e-9):
                return name
        return "xz"


def skeleton(model, t: np.ndarray, q: np.ndarray, traced_frame: str | None = None) -> Skeleton:
    """The stick figure of ``model`` (a ``pinocchio.Model``) along ``q`` (n_t × nq) at times ``t``."""
    import pinocchio as pin

    data = model.createData()
    frames = [k for k, f in enumerate(model.frames) if f.type == pin.FrameType.OP_FRAME]
    if traced_frame is not None and model.existFrame(traced_frame):
        fid = model.getFrameId(traced_frame)
        if fid not in frames:
            frames.append(fid)
    n_joint = model.njoints
    q = np.atleast_2d(np.asarray(q, float))
    pts = np.zeros((q.shape[0], n_joint + len(frames), 3))
    for k, qk in enumerate(q):
        pin.forwardKinematics(model, data, qk)
        pin.updateFramePlacements(model, data)
        for i in range(n_joint):
            pts[k, i] = data.oMi[i].translation
        for m, fid in enumerate(frames):
            pts[k, n_joint + m] = data.oMf[fid].translation
    segments = [(int(model.parents[i]), i) for i in range(1, n_joint)]
    segments += [(int(model.frames[fid].parentJoint), n_joint + m) for m, fid in enumerate(frames)]
    names = ["world"] + list(model.names)[1:] + [model.frames[fid].name for fid in frames]
    if traced_frame is not None and traced_frame in names:
        traced = names.index(traced_frame)
    else:
        traced = len(names) - 1
    return Skeleton(np.asarray(t, float), pts, segments, names, traced)


def _frame_indices(n: int, frames: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(frames, n)).round().astype(int))


def _limits(xy: np.ndarray) -> tuple[tuple[float, float], tuple[float, float]]:
    lo, hi = xy.reshape(-1, 2).min(axis=0), xy.reshape(-1, 2).max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1e-3) * 1.1
    return (centre[0] - half, centre[0] + half), (centre[1] - half, centre[1] + half)


def _axes(sk: Skeleton, figsize=(4.0, 4.0)):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plane = sk.plane()
    i, j = _PLANES[plane]
    xy = sk.points[:, :, [i, j]]
    fig, ax = plt.subplots(figsize=figsize)
    (x0, x1), (y0, y1) = _limits(xy)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{plane[0]} [m]")
    ax.set_ylabel(f"{plane[1]} [m]")
    ax.grid(True, alpha=0.3)
    return plt, fig, ax, xy


def _segments_xy(xy_k: np.ndarray, segments) -> tuple[np.ndarray, np.ndarray]:
    """x and y of all segments of one pose as one polyline with NaN breaks (one Line2D, cheap)."""
    xs, ys = [], []
    for a, b in segments:
        xs += [xy_k[a, 0], xy_k[b, 0], np.nan]
        ys += [xy_k[a, 1], xy_k[b, 1], np.nan]
    return np.asarray(xs), np.asarray(ys)


def write_gif(path, sk: Skeleton, frames: int = MAX_FRAMES, dpi: int = DPI, title: str = "") -> int:
    """Write the animation to ``path`` (GIF); returns the number of frames written.

    The frames are ``min(frames, n_t)`` instants equally spaced over ``sk.t``, each labelled with its time
    (so no two frames are identical and the GIF encoder keeps them all); the GIF plays the motion at its
    real speed, clipped to 4–20 frames per second. The static part (axes, the traced path) is drawn once
    and each frame blits the moving stick figure on it (Agg canvas), then Pillow writes the GIF, the
    encoder matplotlib's ``PillowWriter`` uses, without its full redraw per frame.
    """
    from PIL import Image

    plt, fig, ax, xy = _axes(sk, figsize=(3.6, 3.6))
    try:
        fig.set_dpi(dpi)
        idx = _frame_indices(len(sk.t), frames)
        ax.plot(xy[:, sk.traced, 0], xy[:, sk.traced, 1], color="tab:orange", lw=0.8, alpha=0.7)
        ax.set_title(title, fontsize=8, loc="left")
        line, = ax.plot([], [], "-o", color="tab:blue", lw=2, ms=3, animated=True)
        tip, = ax.plot([], [], "o", color="tab:orange", ms=4, animated=True)
        clock = ax.text(0.98, 0.02, "", transform=ax.transAxes, ha="right", va="bottom", fontsize=7,
                        animated=True)
        fig.subplots_adjust(left=0.2, right=0.96, bottom=0.14, top=0.9)
        canvas = fig.canvas
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
        span = float(sk.t[-1] - sk.t[0]) if len(sk.t) > 1 else 1.0
        digits = 2 if span / max(len(idx), 1) >= 0.01 else 4
        images = []
        for k in idx:
            canvas.restore_region(background)
            line.set_data(*_segments_xy(xy[k], sk.segments))
            tip.set_data([xy[k, sk.traced, 0]], [xy[k, sk.traced, 1]])
            clock.set_text(f"t = {sk.t[k]:.{digits}f} s")
            for artist in (line, tip, clock):
                ax.draw_artist(artist)
            rgba = np.asarray(canvas.buffer_rgba())
            frame = Image.fromarray(rgba[:, :, :3].copy())
            # one palette for all frames (the first frame's: every colour is on it), the fast quantizer
            images.append(frame.quantize(colors=64, method=Image.Quantize.FASTOCTREE) if not images
                          else frame.quantize(palette=images[0]))
    finally:
        plt.close(fig)
    fps = float(np.clip((len(idx) - 1) / span if span > 0 else 10.0, 4.0, 20.0))
    images[0].save(str(path), format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps),
                   loop=0, disposal=1)
    return len(images)


def strobe_figure(sk: Skeleton, poses: int = STROBE_POSES, title: str = ""):
    """Several poses overlaid (earlier ones fainter), the traced frame's path and its pose at each one."""
    plt, fig, ax, xy = _axes(sk, figsize=(5.0, 5.0))
    ax.plot(xy[:, sk.traced, 0], xy[:, sk.traced, 1], color="tab:orange", lw=1.0,
            label=f"path of {sk.names[sk.traced]}")
    idx = _frame_indices(len(sk.t), poses)
    for m, k in enumerate(idx):
        alpha = 0.15 + 0.85 * (m + 1) / len(idx)
        ax.plot(*_segments_xy(xy[k], sk.segments), "-o", color="tab:blue", lw=1.8, ms=2.5, alpha=alpha)
        ax.annotate(f"{sk.t[k]:.1f} s", xy[k, sk.traced], fontsize=6, alpha=alpha, xytext=(3, 3),
                    textcoords="offset points")
    ax.legend(fontsize=7, loc="best")
    ax.set_title(title or "Motion (earlier poses fainter)", fontsize=9)
    fig.tight_layout()
    return fig
