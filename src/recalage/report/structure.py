"""Pictures of the structure (matplotlib 3-D, Agg: renders headless without a GPU).

The mesh coloured by the element CRE map from three viewpoints, the channels as coloured points on
the structure, and measured against model mode shapes at the sensor points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .figures import C_MODEL, C_SEL, C_TEST, new_figure

#: (elevation, azimuth, name) of the viewpoints [deg]
VIEWS = ((25.0, -60.0, "isometric"), (0.0, -90.0, "front (x-z)"), (90.0, -90.0, "top (x-y)"))


@dataclass(frozen=True)
class Geometry:
    """What the pictures need of a model: node coordinates and element outlines.

    Attributes
    ----------
    node_ids : ndarray of int, shape (n_nodes,)
        Sorted.
    coords : ndarray, shape (n_nodes, 3)
        [m].
    polygons : list of ndarray
        Node indices (into ``node_ids``) of each surface element's corners.
    poly_elements : ndarray of int
        Row of each polygon in the element table.
    lines : ndarray of int, shape (n_lines, 2)
        Node indices of each line element.
    line_elements : ndarray of int
        Row of each line in the element table.
    """

    node_ids: np.ndarray
    coords: np.ndarray
    polygons: list
    poly_elements: np.ndarray
    lines: np.ndarray
    line_elements: np.ndarray

    @classmethod
    def of(cls, model) -> "Geometry | None":
        """The geometry of a :class:`recalage.model.Model` (None without nodes)."""
        dm = model.dofmap
        ids = np.asarray(dm.node_ids)
        if ids.size == 0:
            return None
        polys, pe, lines, le = [], [], [], []
        el = model.elements
        if el is not None:
            for i, nodes in enumerate(el.nodes):
                nodes = np.asarray(nodes)
                pos = np.searchsorted(ids, nodes)
                ok = (pos < ids.size) & (ids[np.minimum(pos, ids.size - 1)] == nodes)
                if not ok.all():
                    continue
                if pos.size == 2:
                    lines.append(pos)
                    le.append(i)
                elif pos.size >= 3:
                    corners = pos[: pos.size // 2] if pos.size in (6, 8) else pos
                    polys.append(corners)
                    pe.append(i)
        return cls(ids, np.asarray(dm.coords, float), polys, np.asarray(pe, int),
                   np.asarray(lines, int).reshape(-1, 2), np.asarray(le, int))

    @property
    def size(self) -> float:
        """Largest extent of the structure [m] (1 for a point)."""
        ext = np.ptp(self.coords, axis=0)
        return float(ext.max()) if ext.max() > 0 else 1.0

    def node_index(self, nodes) -> np.ndarray:
        """Rows of ``coords`` of the given node ids (-1 where unknown)."""
        nodes = np.asarray(nodes)
        pos = np.minimum(np.searchsorted(self.node_ids, nodes), self.node_ids.size - 1)
        return np.where(self.node_ids[pos] == nodes, pos, -1)


AXES = "xyz"


def plane_of(g: Geometry, sensors=None) -> tuple[int, int] | None:
    """The two coordinates to draw a flat (planar or straight) structure in, or None for a 3-D one.

    A straight or planar structure is drawn in 2-D: the in-plane coordinates, or for a straight
    one its axis and the direction most sensors measure along.
    """
    ext = np.ptp(g.coords, axis=0)
    if ext.min() > 1e-3 * g.size:
        return None
    score = ext / g.size
    if sensors is not None and sensors.n:
        tr = ~np.asarray(sensors.rotational, bool)
        if tr.any():
            score = score + 0.5 * np.abs(sensors.directions[tr]).mean(axis=0)
    d = sorted(int(i) for i in np.argsort(-score)[:2])
    return d[0], d[1]


def _axes2d(fig, n: int, i: int, g: Geometry, dims, points=None, title: str = ""):
    ax = fig.add_subplot(1, n, i + 1) if n else fig.add_subplot(111)
    P = g.coords[:, dims] if points is None else np.vstack([g.coords[:, dims], points])
    lo, hi = P.min(axis=0), P.max(axis=0)
    span = np.maximum(hi - lo, 0.0)
    pad = 0.05 * max(span.max(), g.size)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - max(pad, 0.15 * g.size * (span[1] < 1e-3 * g.size)), hi[1] + pad)
    if span.min() > 0.05 * span.max():
        ax.set_aspect("equal")
    ax.set_xlabel(f"{AXES[dims[0]]} [m]", fontsize=8)
    ax.set_ylabel(f"{AXES[dims[1]]} [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    if title:
        ax.set_title(title, fontsize=8)
    return ax


def _wire2d(ax, g: Geometry, dims, color="0.7", lw=0.4, alpha=0.7) -> None:
    from matplotlib.collections import LineCollection, PolyCollection

    if g.polygons:
        ax.add_collection(PolyCollection([g.coords[p][:, dims] for p in g.polygons], facecolors="none",
                                         edgecolors=color, linewidths=lw, alpha=alpha))
    if g.lines.size:
        ax.add_collection(LineCollection(g.coords[g.lines][:, :, dims], colors=color, linewidths=max(lw, 1.0),
                                         alpha=alpha))


def _axes3d(fig, n: int, i: int, g: Geometry, view):
    ax = fig.add_subplot(1, n, i + 1, projection="3d")
    ext = np.ptp(g.coords, axis=0)
    ax.set_box_aspect(np.maximum(ext, 0.04 * g.size))
    lo, hi = g.coords.min(axis=0), g.coords.max(axis=0)
    pad = 0.04 * g.size
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_zlim(lo[2] - pad, hi[2] + pad)
    ax.view_init(elev=view[0], azim=view[1])
    ax.set_title(view[2], fontsize=8)
    ax.set_xlabel("x [m]", fontsize=7, labelpad=-6)
    ax.set_ylabel("y [m]", fontsize=7, labelpad=-6)
    ax.set_zlabel("z [m]", fontsize=7, labelpad=-6)
    ax.tick_params(labelsize=5, pad=-2)
    return ax


def _wire(ax, g: Geometry, color="0.75", lw=0.3, alpha=0.6) -> None:
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    if g.polygons:
        ax.add_collection3d(Poly3DCollection([g.coords[p] for p in g.polygons], facecolors="none",
                                             edgecolors=color, linewidths=lw, alpha=alpha))
    if g.lines.size:
        ax.add_collection3d(Line3DCollection(g.coords[g.lines], colors=color, linewidths=max(lw, 0.8), alpha=alpha))


def error_map_figure(g: Geometry, element_share: np.ndarray, *, title: str, views=VIEWS):
    """The mesh coloured by each element's share of the CRE [%] (log colour scale) from ``views``.

    Parameters
    ----------
    element_share : ndarray, shape (n_elem,)
        Share of the CRE of each element of the model's element table [%].
    """
    from matplotlib.colors import LogNorm
    from matplotlib.cm import ScalarMappable
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    s = np.asarray(element_share, float)
    top = s.max() if s.size and s.max() > 0 else 1.0
    norm = LogNorm(vmin=top * 1e-3, vmax=top)
    cmap = "inferno_r"
    sm = ScalarMappable(norm=norm, cmap=cmap)

    def colours(elements):
        return sm.to_rgba(np.clip(s[elements], top * 1e-3, top))

    def draw2d(ax, dims):
        from matplotlib.collections import LineCollection, PolyCollection

        if g.polygons:
            fc = colours(g.poly_elements)
            ax.add_collection(PolyCollection([g.coords[p][:, dims] for p in g.polygons], facecolors=fc,
                                             edgecolors=fc, linewidths=0.1))
        if g.lines.size:
            ax.add_collection(LineCollection(g.coords[g.lines][:, :, dims], colors=colours(g.line_elements),
                                             linewidths=6.0))

    def draw3d(ax):
        if g.polygons:
            fc = colours(g.poly_elements)
            ax.add_collection3d(Poly3DCollection([g.coords[p] for p in g.polygons], facecolors=fc,
                                                 edgecolors=fc, linewidths=0.1))
        if g.lines.size:
            ax.add_collection3d(Line3DCollection(g.coords[g.lines], colors=colours(g.line_elements), linewidths=3.0))

    label = "element share of the CRE [%] (log)"
    return _plane_or_views(g, views, sm, draw2d, draw3d, title=title, label=label, label3d=label,
                           size3d=(4.2, 4.4), title2d="in its plane")


def _plane_or_views(g: Geometry, views, sm, draw2d, draw3d, *, title: str, label: str, label3d: str,
                    size3d: tuple, title2d: str = ""):
    """The figure skeleton of a coloured structure: one 2-D axis for a planar model (``draw2d(ax,
    dims)``), else one 3-D axis per view (``draw3d(ax)``), a colour bar of ``sm`` and the title."""
    dims = plane_of(g)
    if dims is not None:
        fig, _ = new_figure(8.0, 3.6, none=True)
        ax = _axes2d(fig, 1, 0, g, dims, title=title2d)
        draw2d(ax, dims)
        fig.colorbar(sm, ax=ax, label=label)
    else:
        n = len(views)
        fig, _ = new_figure(size3d[0] * n + 1.0, size3d[1], none=True)
        for i, v in enumerate(views):
            draw3d(_axes3d(fig, n, i, g, v))
        fig.colorbar(sm, ax=fig.axes, shrink=0.7, label=label3d)
    fig.suptitle(title, fontsize=10)
    return fig


def sensor_map_figure(g: Geometry, nodes, values, *, flagged: dict, labels, title: str, views=VIEWS[:2]):
    """Every channel as a point on the structure, coloured by its misfit (log); flagged ones named.

    Parameters
    ----------
    nodes : ndarray of int, shape (m,)
        Node of each channel.
    values : ndarray, shape (m,)
        Channel misfit (the sensor indicator).
    flagged : dict
        Label -> text for the flagged channels.
    labels : ndarray of str, shape (m,)
    """
    from matplotlib.colors import LogNorm
    from matplotlib.cm import ScalarMappable

    v = np.asarray(values, float)
    rows = g.node_index(nodes)
    ok = rows >= 0
    pos = v[v > 0]
    norm = LogNorm(vmin=pos.min() if pos.size else 1e-12, vmax=pos.max() if pos.size else 1.0)
    sm = ScalarMappable(norm=norm, cmap="viridis")
    order = np.argsort(v)  # the worst drawn last, on top
    order = order[ok[order]]
    colours = sm.to_rgba(np.maximum(v[order], norm.vmin))

    def draw2d(ax, dims):
        _wire2d(ax, g, dims)
        p = g.coords[rows[order]][:, dims]
        ax.scatter(p[:, 0], p[:, 1], c=colours, s=30, edgecolors="k", linewidths=0.3, zorder=3)
        for j in order:
            if str(labels[j]) in flagged:
                q = g.coords[rows[j]][list(dims)]
                ax.scatter([q[0]], [q[1]], s=120, facecolors="none", edgecolors=C_SEL, linewidths=1.4, zorder=4)
                ax.annotate(f"{labels[j]}: {flagged[str(labels[j])]}", (q[0], q[1]), xytext=(6, 10),
                            textcoords="offset points", color=C_SEL, fontsize=7)

    def draw3d(ax):
        _wire(ax, g)
        p = g.coords[rows[order]]
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=colours, s=14, depthshade=False, edgecolors="k", linewidths=0.2)
        for j in order:
            if str(labels[j]) in flagged:
                q = g.coords[rows[j]]
                ax.scatter([q[0]], [q[1]], [q[2]], s=60, facecolors="none", edgecolors=C_SEL, linewidths=1.2,
                           depthshade=False)
                ax.text(q[0], q[1], q[2], f" {labels[j]}", color=C_SEL, fontsize=7)

    return _plane_or_views(g, views, sm, draw2d, draw3d, title=title, label="channel misfit [-]",
                           label3d="channel misfit, fraction of the modes' energy norm [-]", size3d=(4.6, 4.6))


def node_vectors(g: Geometry, sensors, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Displacement vectors at the sensor nodes from channel readings along their directions.

    Parameters
    ----------
    sensors : Sensors
    values : ndarray, shape (m,)
        Real reading of each channel.

    Returns
    -------
    rows : ndarray of int, shape (p,)
        Rows of ``g.coords`` of the nodes carrying translation channels.
    vectors : ndarray, shape (p, 3)
        Sum of reading x direction over each node's channels [m] (exact for orthogonal triads).
    """
    trans = ~np.asarray(sensors.rotational, bool)
    rows = g.node_index(sensors.nodes)
    use = trans & (rows >= 0)
    uniq, inv = np.unique(rows[use], return_inverse=True)
    vec = np.zeros((uniq.size, 3))
    np.add.at(vec, inv, values[use, None] * sensors.directions[use])
    return uniq, vec


def _real(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x)
    if np.iscomplexobj(x):
        k = int(np.argmax(np.abs(x)))
        x = np.real(x * np.exp(-1j * np.angle(x[k])))
    return np.asarray(x, float)


def mode_shapes_figure(g: Geometry, sensors, measured: np.ndarray, model: np.ndarray, captions, *,
                       title: str, view=VIEWS[0], ncols: int = 3):
    """Measured against model mode shapes at the sensor points, one panel per mode.

    Parameters
    ----------
    sensors : Sensors
    measured : ndarray, shape (m, n)
        Measured shapes (displacement, any scale; complex ones made real).
    model : ndarray, shape (m, n)
        Paired model shapes at the same channels (NaN columns for unpaired modes); each is scaled
        to the measured one (least squares) before drawing.
    captions : sequence of str, shape (n,)
    """
    n = measured.shape[1]
    ncols = min(ncols, n)
    nrows = int(np.ceil(n / ncols))
    dims = plane_of(g, sensors)
    flat = dims is not None
    fig, _ = new_figure((4.2 if flat else 3.6) * ncols + 0.4, (2.6 if flat else 3.5) * nrows + 0.5, none=True)
    for j in range(n):
        ut = _real(measured[:, j])
        rows, vt = node_vectors(g, sensors, ut)
        big = np.abs(vt).max() if vt.size else 0.0
        scale = 0.12 * g.size / big if big > 0 else 0.0
        p0 = g.coords[rows]
        pt = p0 + scale * vt
        pm = None
        phi = np.asarray(model[:, j])
        if np.all(np.isfinite(phi)):
            phi = _real(phi)
            den = float(phi @ phi)
            a = float(phi @ ut) / den if den > 0 else 0.0
            pm = p0 + scale * node_vectors(g, sensors, a * phi)[1]
        if flat:
            ax = fig.add_subplot(nrows, ncols, j + 1)
            allp = np.vstack([g.coords, pt] + ([pm] if pm is not None else []))[:, dims]
            lo, hi = allp.min(axis=0), allp.max(axis=0)
            pad = 0.05 * g.size
            ax.set_xlim(lo[0] - pad, hi[0] + pad)
            ax.set_ylim(lo[1] - pad, hi[1] + pad)
            _wire2d(ax, g, dims, alpha=0.5)
            o = np.argsort(p0[:, dims[0]] + 1e-3 * p0[:, dims[1]])
            ax.plot(pt[o][:, dims[0]], pt[o][:, dims[1]], "o-", ms=3.5, lw=0.8, color=C_TEST, label="measured")
            if pm is not None:
                ax.plot(pm[o][:, dims[0]], pm[o][:, dims[1]], "x--", ms=4.5, lw=0.8, color=C_MODEL, label="model")
            ax.set_xlabel(f"{AXES[dims[0]]} [m]", fontsize=7)
            ax.set_ylabel(f"{AXES[dims[1]]} [m] (magnified)", fontsize=7)
            ax.tick_params(labelsize=6)
        else:
            ax = fig.add_subplot(nrows, ncols, j + 1, projection="3d")
            allp = np.vstack([g.coords, pt] + ([pm] if pm is not None else []))
            ext = np.ptp(allp, axis=0)
            ax.set_box_aspect(np.maximum(ext, 0.04 * g.size))
            ax.view_init(elev=view[0], azim=view[1])
            _wire(ax, g, alpha=0.35)
            ax.scatter(*p0.T, s=3, color="0.5", depthshade=False)
            ax.scatter(*pt.T, s=10, color=C_TEST, depthshade=False, label="measured")
            if pm is not None:
                ax.scatter(*pm.T, s=14, marker="x", color=C_MODEL, depthshade=False, label="model", linewidths=0.8)
                for q0, q1 in zip(pt, pm):
                    ax.plot(*np.column_stack([q0, q1]), color=C_SEL, lw=0.4)
            ax.tick_params(labelsize=4, pad=-3)
            ax.set_xlabel("x [m]", fontsize=6, labelpad=-8)
            ax.set_ylabel("y [m]", fontsize=6, labelpad=-8)
            ax.set_zlabel("z [m]", fontsize=6, labelpad=-8)
        ax.set_title(str(captions[j]), fontsize=7.5)
        if j == 0:
            ax.legend(fontsize=6, loc="upper left")
    fig.suptitle(title, fontsize=10)
    return fig
