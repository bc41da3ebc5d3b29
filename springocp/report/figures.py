"""Figure makers shared by the workflows (matplotlib, Agg backend)."""

from __future__ import annotations

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def time_series_figure(t: np.ndarray, values: np.ndarray, labels: list[str], ylabel: str, title: str = "",
                       spans: list[tuple[float, float]] | None = None):
    """One axis, one line per column of ``values`` against ``t``; shaded ``spans`` (e.g. rest windows)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.6))
    values = np.atleast_2d(np.asarray(values).T).T if np.ndim(values) == 1 else np.asarray(values)
    for k in range(values.shape[1]):
        ax.plot(t, values[:, k], label=labels[k] if k < len(labels) else f"{k}")
    for a, b in spans or []:
        ax.axvspan(a, b, color="0.9", zorder=0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def spring_profiles_figure(profiles: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]):
    """One panel per spring: torque w(q) with dashed vertical lines at the interpolation nodes (Fig. 5a)."""
    plt = _plt()
    fig, axes = plt.subplots(1, len(profiles), figsize=(4 * len(profiles), 3.2), squeeze=False)
    for ax, (name, q, w, nodes) in zip(axes[0], profiles):
        ax.plot(q, w)
        for node in nodes:
            ax.axvline(node, color="0.7", ls="--", lw=0.7)
        ax.set_title(f"spring on {name}")
        ax.set_xlabel("q")
        ax.set_ylabel("w(q)")
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig
