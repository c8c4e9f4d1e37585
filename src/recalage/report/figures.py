"""PNG figures (matplotlib, Agg): localisation bars, sensor indicators (the paper's Figs. 3-6)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import MissingDependencyError
from ..io.atomic import atomic_path


def _plt():
    try:
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - matplotlib is a dependency
        raise MissingDependencyError("matplotlib", "figures") from exc
    return plt


def _axes(labels, height: float):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(max(5.0, 0.28 * len(labels) + 2), height), dpi=110)
    ax.set_xticks(range(len(labels)))
    ax.set_xticklabels([str(l) for l in labels], rotation=90 if len(labels) > 30 else 0, fontsize=7)
    return plt, fig, ax


def _finish(plt, fig, ax, path, title: str, xlabel: str, ylabel: str) -> Path:
    ax.set_title(title, fontsize=9)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return Path(path)


def bar_figure(path: str | Path, labels, values, *, title: str, xlabel: str, ylabel: str,
               highlight=()) -> Path:
    """A bar chart written atomically to ``path`` (PNG); ``highlight`` labels in red."""
    plt, fig, ax = _axes(labels, 3.2)
    colors = ["tab:red" if str(l) in set(map(str, highlight)) else "tab:blue" for l in labels]
    ax.bar(range(len(labels)), values, color=colors)
    return _finish(plt, fig, ax, path, title, xlabel, ylabel)


def per_mode_sensor_figure(path: str | Path, labels, per_mode: np.ndarray, weights: np.ndarray,
                           mode_labels, *, title: str) -> Path:
    """Stacked bars: each mode's weighted share of the sensor indicator (the paper's Fig. 6)."""
    plt, fig, ax = _axes(labels, 3.4)
    bottom = np.zeros(len(labels))
    for j in range(per_mode.shape[1]):
        v = weights[j] * per_mode[:, j]
        ax.bar(range(len(labels)), v, bottom=bottom, label=f"mode {mode_labels[j]}")
        bottom += v
    ax.legend(fontsize=7)
    return _finish(plt, fig, ax, path, title, "sensor", "z_j xi_sens^2")
