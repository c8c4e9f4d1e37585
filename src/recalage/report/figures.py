"""Charts of a study (matplotlib, no pyplot state, Agg): localisation, sensor indicator, convergence, MAC.

Every function returns a :class:`matplotlib.figure.Figure`; :func:`png_bytes` renders it once and
:func:`save_png` writes those bytes atomically, so the PNG files and the figures embedded in
report.html are the same pictures. Axis labels say what is drawn, in words, with units; titles
carry the study's name and its xi_T.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import MissingDependencyError
from ..io.atomic import atomic_path

#: colours used throughout (selected / flagged vs the rest)
C_SEL, C_OTHER, C_THR, C_MODEL, C_TEST = "#c0392b", "#4a78b0", "#333333", "#e67e22", "#1f4e9c"
C_NONE = "#b8bcc2"

#: bar charts name at most this many items; beyond, the largest ones (the others are summed up)
MAX_BARS = 30


def new_figure(width: float, height: float, **subplots):
    """A Figure (not registered with pyplot) and its axes."""
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - matplotlib is a dependency
        raise MissingDependencyError("matplotlib", "figures") from exc
    fig = Figure(figsize=(width, height), dpi=110, layout="constrained")
    if subplots.pop("none", False):
        return fig, None
    return fig, fig.subplots(**subplots)


def png_bytes(fig) -> bytes:
    """The figure rendered as PNG."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def save_png(data: bytes, path: str | Path) -> Path:
    """Write PNG bytes atomically."""
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(data)
    return Path(path)


def title_of(name: str, what: str, xi_T: float | None = None) -> str:
    """``"<study>: <what> (xi_T = x.xx %)"``."""
    t = f"{name}: {what}" if name else what
    return t + (f"  (ξ_T = {xi_T:.3g} %)" if xi_T is not None else "")


def _top(labels, values, n: int = MAX_BARS):
    v = np.asarray(values, float)
    order = np.argsort(-v)
    keep = np.sort(order[:n]) if len(v) <= n else order[:n]
    return [str(labels[i]) for i in keep], v[keep], len(v) - len(keep)


def localisation_figure(labels, contributions, selected, delta: float, *, title: str, ax=None, candidates=None):
    """Bars of each part's share of the CRE [%], the threshold delta x max drawn, selected parts in red.

    Parameters
    ----------
    labels : sequence of str, shape (n,)
    contributions : array_like, shape (n,)
        xi_ET^2 of each part (units of xi_r^2; only their shares are drawn).
    selected : sequence of str
    delta : float
        Localisation threshold (relative to the largest part).
    candidates : sequence of str, optional
        The parts that own free parameters (the others are drawn grey: they cannot be corrected).
    """
    c = np.asarray(contributions, float)
    tot = c.sum() if c.sum() > 0 else 1.0
    lab, v, rest = _top(labels, 100 * c / tot)
    fig = None
    if ax is None:
        fig, ax = new_figure(max(5.5, 0.32 * len(lab) + 2.5), 3.6)
    sel = set(map(str, selected))
    cand = None if not candidates else set(map(str, candidates))
    colors = [C_SEL if l in sel else (C_OTHER if cand is None or l in cand else C_NONE) for l in lab]
    ax.bar(range(len(lab)), v, color=colors)
    ax.set_xticks(range(len(lab)))
    ax.set_xticklabels(lab, rotation=90 if len(lab) > 8 or max(map(len, lab or [""])) > 8 else 0, fontsize=7)
    thr = delta * (100 * c.max() / tot if c.size else 0.0)
    ax.axhline(thr, color=C_THR, ls="--", lw=1)
    from matplotlib.patches import Patch
    from matplotlib.lines import Line2D

    handles = [Patch(color=C_SEL), Patch(color=C_OTHER), Line2D([], [], color=C_THR, ls="--")]
    names = ["selected for correction", "not selected", f"threshold: δ = {delta:g} × largest share"]
    if cand is not None and any(l not in cand for l in lab):
        handles.insert(2, Patch(color=C_NONE))
        names.insert(2, "no free parameter")
    ax.legend(handles, names, fontsize=7, loc="upper left", ncol=len(names), frameon=False)
    ax.set_ylim(0, max(v.max() if v.size else 1.0, thr) * 1.25)
    ax.set_ylabel("share of the CRE [%]")
    ax.set_xlabel("substructure" + (f" (the {len(lab)} largest of {len(lab) + rest})" if rest else ""))
    import textwrap

    ax.set_title("\n".join(textwrap.wrap(title, 110)), fontsize=9)
    return fig


def iterations_figure(panels: Sequence[dict], *, title: str):
    """One localisation panel per iteration; ``panels`` items have labels, contributions, selected,
    delta and a caption."""
    n = len(panels)
    nlab = max(min(len(p["labels"]), MAX_BARS) for p in panels)
    fig, axes = new_figure(max(6.0, 0.3 * nlab + 2.5), 2.6 * n + 0.4, nrows=n, ncols=1, squeeze=False)
    for ax, p in zip(axes[:, 0], panels):
        localisation_figure(p["labels"], p["contributions"], p["selected"], p["delta"], title=p["caption"], ax=ax,
                            candidates=p.get("candidates"))
    fig.suptitle(title, fontsize=10)
    return fig


def sensor_threshold(indicator: np.ndarray, z_threshold: float) -> float:
    """The indicator value at robust z = ``z_threshold`` (the detection rule of
    :func:`recalage.updating.sensors.robust_z` mapped back: (med + z 1.4826 MAD)^2 on sqrt)."""
    a = np.sqrt(np.clip(np.asarray(indicator, float), 0, None))
    med = np.median(a)
    mad = 1.4826 * np.median(np.abs(a - med))
    return float((med + z_threshold * mad) ** 2)


def sensor_figure(labels, indicator, *, flagged: dict, z_threshold: float, title: str):
    """Sensor indicator on a log scale, the detection threshold drawn, flagged channels in red and
    labelled with their diagnosis and the action taken; beyond :data:`MAX_BARS` channels, the
    largest ones.

    Parameters
    ----------
    labels : sequence of str, shape (m,)
    indicator : array_like, shape (m,)
        xi_sens_T^2 (eq. 20, fraction of the modes' energy norm D^2).
    flagged : dict
        Channel label -> text ("gain -> corrected") for the flagged channels.
    z_threshold : float
        Robust z-score of the detection rule.
    """
    ind = np.asarray(indicator, float)
    lab, v, rest = _top(labels, ind)
    if rest == 0:
        lab, v = [str(l) for l in labels], ind
    fig, ax = new_figure(max(6.0, 0.3 * len(lab) + 2.5), 4.0)
    floor = max(v[v > 0].min() if np.any(v > 0) else 1e-12, 1e-300)
    colors = [C_SEL if l in flagged else C_OTHER for l in lab]
    ax.bar(range(len(lab)), np.maximum(v, floor * 0.5), color=colors)
    ax.set_yscale("log")
    thr = sensor_threshold(ind, z_threshold)
    ax.axhline(thr, color=C_THR, ls="--", lw=1)
    for i, l in enumerate(lab):
        if l in flagged:
            ax.annotate(flagged[l], (i, v[i]), xytext=(3, 4), textcoords="offset points", fontsize=6.5,
                        rotation=45, color=C_SEL)
    ax.set_xticks(range(len(lab)))
    ax.set_xticklabels(lab, rotation=90 if len(lab) > 12 else 0, fontsize=7)
    ax.set_xlabel("channel" + (f" (the {len(lab)} largest of {len(lab) + rest})" if rest else ""))
    ax.set_ylabel("channel misfit, fraction of the\nmodes' energy norm [-] (log)")
    from matplotlib.patches import Patch
    from matplotlib.lines import Line2D

    ax.legend([Patch(color=C_SEL), Patch(color=C_OTHER), Line2D([], [], color=C_THR, ls="--")],
              ["flagged as defective", "healthy", f"detection threshold (robust z = {z_threshold:g})"],
              fontsize=7, loc="upper right", ncol=3, frameon=False)
    ax.set_ylim(top=max(v.max(), thr) * 30)
    ax.set_title(title, fontsize=9)
    return fig


def sensor_per_mode_figure(labels, per_mode, weights, mode_labels, *, title: str, case: str = "mode"):
    """Each mode's share of every channel's weighted misfit (stacked, largest channels); ``case``
    names the columns in the legend ("mode", or "" for FRF cases labelled "f Hz/excitation")."""
    per = np.asarray(per_mode, float) * np.asarray(weights, float)[None, :]
    tot = per.sum(axis=1)
    lab, _, rest = _top(labels, tot)
    idx = [list(map(str, labels)).index(l) for l in lab]
    fig, ax = new_figure(max(6.0, 0.3 * len(lab) + 2.5), 3.8)
    big = tot.sum() if tot.sum() > 0 else 1.0
    bottom = np.zeros(len(lab))
    for j in range(per.shape[1]):
        v = 100 * per[idx, j] / big
        ax.bar(range(len(lab)), v, bottom=bottom, label=f"{case} {mode_labels[j]}".strip())
        bottom += v
    ax.set_xticks(range(len(lab)))
    ax.set_xticklabels(lab, rotation=90 if len(lab) > 12 else 0, fontsize=7)
    ax.set_xlabel("channel" + (f" (the {len(lab)} largest of {len(lab) + rest})" if rest else ""))
    ax.set_ylabel("share of the total channel misfit [%]")
    ax.legend(fontsize=6.5, ncol=max(1, per.shape[1] // 6), loc="upper right")
    ax.set_title(title, fontsize=9)
    return fig


def convergence_figure(iterations: Sequence[dict], *, xi_0: float | None, noise_floor: float | None,
                       noise_band: tuple | None = None, title: str):
    """xi_T per iteration against the target xi_0 and the noise floor (what the data allow).

    Parameters
    ----------
    iterations : sequence of dict
        result.json ``iterations`` items (``iteration``, ``xi_T``, ``selected``).
    noise_band : (low, high), optional
        An interval of the noise floor, shaded.
    """
    k = [int(it["iteration"]) for it in iterations]
    x = [float(it["xi_T"]) for it in iterations]
    fig, ax = new_figure(6.0, 3.6)
    ax.plot(k, x, "o-", color=C_TEST, label="global CRE ξ_T")
    for kk, xx, it in zip(k, x, iterations):
        if kk and not it.get("selected"):
            ax.annotate("significance step", (kk, xx), xytext=(4, 6), textcoords="offset points", fontsize=7)
    if isinstance(xi_0, (int, float)):  # a number (xi_0 = "auto" stops at the noise floor's band, drawn below)
        ax.axhline(xi_0, color=C_THR, ls="--", lw=1, label=f"target ξ_0 = {xi_0:g} %")
    if noise_floor is not None:
        ax.axhline(noise_floor, color=C_SEL, ls=":", lw=1.5, label=f"noise floor {noise_floor:.3g} %")
        if noise_band is not None:
            ax.axhspan(noise_band[0], noise_band[1], color=C_SEL, alpha=0.12, label="noise floor interval")
    ax.set_xticks(k)
    ax.set_xlabel("iteration (0: initial model)")
    ax.set_ylabel("global CRE ξ_T [%]")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    return fig


def mac_figure(mac: np.ndarray, row_labels, col_labels, *, title: str, xlabel: str, ylabel: str):
    """A MAC matrix as a heat map (0 white to 1 dark), values written in the cells when few."""
    mac = np.asarray(mac, float)
    r, c = mac.shape
    fig, ax = new_figure(max(4.2, 0.38 * c + 2.2), max(3.4, 0.34 * r + 1.6))
    im = ax.imshow(mac, vmin=0, vmax=1, cmap="Blues", aspect="auto")
    if r * c <= 400:
        for i in range(r):
            for j in range(c):
                t = f"{mac[i, j]:.2f}"
                ax.text(j, i, "1" if t.startswith("1") else t[1:], ha="center", va="center",
                        fontsize=6, color="white" if mac[i, j] > 0.6 else "black")
    ax.set_xticks(range(c))
    ax.set_xticklabels([str(l) for l in col_labels], fontsize=7, rotation=90 if c > 15 else 0)
    ax.set_yticks(range(r))
    ax.set_yticklabels([str(l) for l in row_labels], fontsize=7)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    fig.colorbar(im, ax=ax, label="MAC [-]", shrink=0.9)
    ax.set_title(title, fontsize=9)
    return fig


def correlation_figure(corr: np.ndarray, labels, *, title: str):
    """Correlation matrix of the corrected parameters (-1 blue, 0 white, +1 red)."""
    corr = np.asarray(corr, float)
    n = corr.shape[0]
    fig, ax = new_figure(max(4.4, 0.42 * n + 2.6), max(3.6, 0.38 * n + 1.8))
    im = ax.imshow(corr, vmin=-1, vmax=1, cmap="RdBu_r")
    if n <= 16:
        for i in range(n):
            for j in range(n):
                ax.text(j, i, f"{corr[i, j]:+.2f}", ha="center", va="center", fontsize=6,
                        color="white" if abs(corr[i, j]) > 0.6 else "black")
    ax.set_xticks(range(n))
    ax.set_xticklabels([str(l) for l in labels], rotation=90, fontsize=7)
    ax.set_yticks(range(n))
    ax.set_yticklabels([str(l) for l in labels], fontsize=7)
    fig.colorbar(im, ax=ax, label="correlation of the corrected parameters [-]", shrink=0.9)
    ax.set_title(title, fontsize=9)
    return fig
