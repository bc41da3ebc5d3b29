"""Figure makers shared by the workflows (matplotlib, Agg backend).

Per-joint quantities get one panel per joint on a shared time axis (:func:`joint_panels_figure`), every
axis carries its unit (:data:`JOINT_UNITS`), and the actuator torque u and the torque without springs
u₀ are drawn solid and dashed. Rest windows (frame stops) are shaded.
"""

from __future__ import annotations

import math

import numpy as np

#: units of a joint's quantities by joint type
JOINT_UNITS = {
    "revolute": {"position": "rad", "velocity": "rad/s", "acceleration": "rad/s²", "torque": "N m",
                 "stiffness": "N m/rad"},
    "prismatic": {"position": "m", "velocity": "m/s", "acceleration": "m/s²", "torque": "N",
                  "stiffness": "N/m"},
}


def unit(kind: str, quantity: str) -> str:
    """The unit of ``quantity`` (position, velocity, acceleration, torque, stiffness) of a joint ``kind``."""
    return JOINT_UNITS["prismatic" if kind == "prismatic" else "revolute"][quantity]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _grid_shape(n: int) -> tuple[int, int]:
    """Rows and columns of n panels: one column up to 3, then two (a 6-DOF arm: 3 × 2)."""
    if n <= 3:
        return n, 1
    cols = 2 if n <= 8 else 3
    return math.ceil(n / cols), cols


def _adjust(fig, width: float, height: float, rows: int) -> None:
    """Fixed margins in inches (tight_layout's layout pass costs more than drawing a few small panels)."""
    fig.subplots_adjust(left=0.75 / width, right=1 - 0.2 / width, bottom=0.55 / height, top=1 - 0.4 / height,
                        hspace=0.45 if rows > 1 else 0.2, wspace=0.35)


def joint_panels_figure(t: np.ndarray, curves: list[tuple[np.ndarray, str | None, dict]], names: list[str],
                        ylabels: list[str], title: str = "", spans: list[tuple[float, float]] | None = None,
                        xlabel: str = "t [s]"):
    """One panel per joint (column), shared time axis: each of ``curves`` = (values (n_t, n_joints), legend
    label or None, matplotlib line style) is drawn in every panel; ``ylabels[j]`` names panel j's axis
    (with its unit); ``spans`` (e.g. rest windows) are shaded; one legend for the figure."""
    plt = _plt()
    from matplotlib.ticker import MaxNLocator

    n = len(names)
    rows, cols = _grid_shape(n)
    width, height = (4.2 * cols if cols > 1 else 7.0), 1.6 * rows + 1.0
    fig, axes = plt.subplots(rows, cols, figsize=(width, height), sharex=True, squeeze=False)
    flat = axes.ravel()
    for j in range(n):
        ax = flat[j]
        for values, label, style in curves:
            v = np.asarray(values)
            v = v[:, None] if v.ndim == 1 else v
            ax.plot(t, v[:, j], label=label if j == 0 else None, **({"lw": 1.2} | dict(style)))
        for a, b in spans or []:
            ax.axvspan(a, b, color="0.9", zorder=0)
        ax.set_ylabel(ylabels[j], fontsize=8)
        ax.text(0.01, 0.97, names[j], transform=ax.transAxes, fontsize=8, va="top", ha="left",
                bbox={"facecolor": "white", "alpha": 0.7, "lw": 0, "pad": 1})
        ax.yaxis.set_major_locator(MaxNLocator(4))
        ax.xaxis.set_major_locator(MaxNLocator(6))
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    for ax in flat[n:]:
        ax.set_visible(False)
    for c in range(cols):  # time label under the lowest visible panel of each column
        visible = [r for r in range(rows) if r * cols + c < n]
        if visible:
            axes[visible[-1], c].set_xlabel(xlabel, fontsize=8)
            axes[visible[-1], c].tick_params(labelbottom=True)
    labelled = [label for _, label, _ in curves if label]
    if title:
        fig.suptitle(title, fontsize=10, x=0.02, ha="left", y=1 - 0.08 / height)
    if labelled:
        fig.legend(loc="upper right", ncol=len(labelled), fontsize=7, frameon=False, bbox_to_anchor=(1.0, 1.0))
    # fixed margins (inches), not tight_layout: the layout pass costs more than drawing six small panels
    fig.subplots_adjust(left=0.75 / width, right=1 - 0.15 / width, bottom=0.5 / height, top=1 - 0.5 / height,
                        hspace=0.12 if cols == 1 else 0.15, wspace=0.75 / 4.2 * cols if cols > 1 else 0.2)
    return fig


def time_series_figure(t: np.ndarray, values: np.ndarray, labels: list[str], ylabel: str, title: str = "",
                       spans: list[tuple[float, float]] | None = None, *, panels: bool | None = None,
                       units: list[str] | str | None = None):
    """Each column of ``values`` against ``t``; shaded ``spans`` (e.g. rest windows).

    ``panels``: one panel per column (``labels`` name the panels, ``ylabel`` and ``units`` — one string
    or one per column — label their axes); default: panels when there are more than 4 columns, or when
    there are several and nothing states a common unit (no ``units``, no ``[unit]`` in ``ylabel``: e.g.
    controls in rad/s and N m/rad, which one unitless axis would mix), else one axis with a legend.
    ``units`` is appended to ``ylabel`` as ``[unit]``.
    """
    values = np.atleast_2d(np.asarray(values).T).T if np.ndim(values) == 1 else np.asarray(values)
    n = values.shape[1]
    unit_list = [units] * n if isinstance(units, str) or units is None else list(units)
    names = [labels[k] if k < len(labels) else f"{k}" for k in range(n)]
    if panels is None:
        mixed = len(set(unit_list)) > 1  # e.g. rad/s and N m/rad: one axis would mix them
        panels = n > 4 or (n > 1 and (mixed or (units is None and "[" not in ylabel)))
    if panels:
        ylabels = [f"{ylabel} [{u}]" if u else ylabel for u in unit_list]
        return joint_panels_figure(t, [(values, None, {})], names, ylabels, title, spans)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for k in range(n):
        ax.plot(t, values[:, k], label=names[k])
    for a, b in spans or []:
        ax.axvspan(a, b, color="0.9", zorder=0)
    ax.set_xlabel("t [s]")
    common = {u for u in unit_list if u}
    ax.set_ylabel(f"{ylabel} [{common.pop()}]" if len(common) == 1 else ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def spring_profiles_figure(profiles: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]], *,
                           units: list[tuple[str, str]] | None = None,
                           visited: list[tuple[float, float] | None] | None = None):
    """One panel per spring: torque w(q) with dashed vertical lines at the interpolation nodes (Fig. 5a).

    ``units[k]`` = (position unit, torque unit) of spring k (default rad, N m); ``visited[k]`` = the range
    of q the motion visits, shaded (what lies outside it only the regularization defines).
    """
    plt = _plt()
    from matplotlib.ticker import MaxNLocator

    n = len(profiles)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3.2 * rows), squeeze=False)
    flat = axes.ravel()
    for k, (name, q, w, nodes) in enumerate(profiles):
        ax = flat[k]
        qu, tu = units[k] if units else ("rad", "N m")
        span = visited[k] if visited else None
        if span is not None:
            ax.axvspan(*span, color="tab:green", alpha=0.12, zorder=0, label="visited by the motion")
        ax.plot(q, w, color="tab:blue", label="w(q)")
        for node in nodes:
            ax.axvline(node, color="0.7", ls="--", lw=0.7)
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_title(f"spring on {name}", fontsize=9)
        ax.set_xlabel(f"q [{qu}]")
        ax.set_ylabel(f"spring torque w [{tu}]")
        ax.grid(True, alpha=0.3)
        ax.xaxis.set_major_locator(MaxNLocator(5))
        ax.yaxis.set_major_locator(MaxNLocator(5))
        if span is not None and k == 0:
            ax.legend(fontsize=7, loc="upper right")
    for ax in flat[n:]:
        ax.set_visible(False)
    _adjust(fig, 4 * cols, 3.2 * rows, rows)
    return fig


def realization_figure(realizations: list, units: list[tuple[str, str]] | None = None):
    """Per spring (a column): the spools' moment arms r(q) (top, the realization's error in the title) and,
    for revolute joints, their contours in the spool's frame (bottom)."""
    from springocp.analysis.realization import spool_contour

    plt = _plt()
    from matplotlib.ticker import MaxNLocator

    n = len(realizations)
    fig, axes = plt.subplots(2, n, figsize=(3.6 * n, 6.0), squeeze=False)
    for k, real in enumerate(realizations):
        qu, _ = units[k] if units else ("rad", "N m")
        ax_r, ax_c = axes[:, k]
        revolute = qu == "rad"
        for sp in real.spools:
            ax_r.plot(real.q, sp.radius * (1000 if revolute else 1),
                      label=f"{sp.role}, k = {sp.stiffness:.3g} N/m, n = {sp.ratio:.3g}")
            if revolute:
                x, y, _ = spool_contour(sp)
                ax_c.plot(1000 * x, 1000 * y, label=sp.role)
        ax_r.set_title(f"{real.joint}: {real.mode}, error {real.error():.1e}", fontsize=8)
        ax_r.set_xlabel(f"q [{qu}]", fontsize=8)
        ax_r.set_ylabel("spool arm r_s [mm]" if revolute else "r_s [m/m]", fontsize=8)
        if real.spools:
            ax_r.legend(fontsize=6, loc="upper right")
        else:  # a zero spring, or one no spool realizes: say so where the arms would be
            ax_r.text(0.5, 0.5, real.note, ha="center", va="center", wrap=True, fontsize=7, transform=ax_r.transAxes)
        if revolute and real.spools:
            ax_c.plot([0], [0], "k+")
            ax_c.set_aspect("equal", adjustable="datalim")
            ax_c.set_xlabel("x [mm] (spool frame)", fontsize=8)
            ax_c.set_ylabel("y [mm]", fontsize=8)
            ax_c.legend(fontsize=6, loc="upper right")
        else:
            ax_c.set_visible(False)
        for ax in (ax_r, ax_c):
            ax.tick_params(labelsize=7)
            ax.xaxis.set_major_locator(MaxNLocator(5))
            ax.yaxis.set_major_locator(MaxNLocator(5))
            ax.grid(True, alpha=0.3)
    _adjust(fig, 3.6 * n, 6.0, 2)
    return fig
