"""Building a :class:`Model` from nodes, element blocks, constraints and parameter specs."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, ModelError
from ..fe.block import ElementBlock
from ..fe.constraints import RigidLink, transformation
from ..fe.dofs import DofMap
from ..fe.stack import ElementStack, concatenate
from .model import ElementTable, Model, Piece
from .parameters import Parameter, Term

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ParameterSpec:
    """How a named parameter acts on the pieces of one substructure.

    Attributes
    ----------
    name : str
    substructure : str
    kind : str
        ``"stiffness_factor"`` (acts on K), ``"mass_factor"`` (on M), or ``"property"``.
    matrix : {"K", "M"}, optional
        For a property: which matrix it scales (default K).
    pieces : tuple of str, optional
        Names of the pieces it scales (e.g. ``("bending",)``, ``("T1",)``); default all of the
        substructure's pieces of that matrix.
    property_name : str, optional
        Element property holding the reference value (e.g. ``"E"``); the reference is read from
        the elements when ``reference`` is not given.
    value, reference : float, optional
        Initial value, and the value the pieces were computed with (factor = (value/reference)^a).
    exponent : float
        a in the power law (3 for a bending piece against a thickness, say).
    lower, upper : float, optional
        Bounds; default value/100 .. value*100 for positive values.
    unit : str
    """

    name: str
    substructure: str
    kind: str = "stiffness_factor"
    matrix: str | None = None
    pieces: tuple | None = None
    property_name: str | None = None
    value: float | None = None
    reference: float | None = None
    exponent: float = 1.0
    lower: float | None = None
    upper: float | None = None
    unit: str = ""


def legacy_parameters(parameters, stacklevel: int = 3):
    """``parameters`` of :meth:`ModelBuilder.build` with the former strings mapped (deprecated).

    "factors" -> None (a K and an M factor per substructure), "none" -> () (no parameter).
    """
    if not isinstance(parameters, str):
        return parameters
    if parameters not in ("factors", "none"):
        raise InputError(f"parameters must be a sequence of ParameterSpec or None, not {parameters!r}")
    import warnings

    warnings.warn(f"parameters={parameters!r} is deprecated: give None (a factor per substructure) or () (none)",
                  DeprecationWarning, stacklevel=stacklevel)
    return None if parameters == "factors" else ()


class ModelBuilder:
    """Collects nodes, element blocks and constraints; :meth:`build` returns a frozen Model.

    Examples
    --------
    A cantilever of ten planar beam elements; its first frequency is the Euler-Bernoulli one,
    (1.8751^2 / 2 pi) sqrt(E I / (rho A)) / L^2 = 28.49 Hz:

    >>> import numpy as np
    >>> from recalage.fe import beam2d, modes
    >>> b = ModelBuilder("cantilever")
    >>> x = np.linspace(0.0, 1.0, 11)
    >>> b = b.add_nodes(np.arange(11), np.column_stack([x, 0 * x, 0 * x]))
    >>> conn = np.column_stack([np.arange(10), np.arange(1, 11)])
    >>> b = b.add_block(beam2d(np.arange(1, 11), conn, b.coordinates(conn), 70e9, 1e-8, 1e-4, 2700.0, "beam"))
    >>> b = b.fix(0, (1, 5))
    >>> model = b.build()
    >>> model.n_dof, model.parameter_names
    (20, ['K_beam', 'M_beam'])
    >>> np.round(modes(model.stiffness(), model.mass(), 2).frequencies_hz, 2)
    array([ 28.49, 178.57])
    """

    def __init__(self, name: str = ""):
        self.name = name
        self._node_ids: list[np.ndarray] = []
        self._coords: list[np.ndarray] = []
        self.blocks: list[ElementBlock] = []
        self._fixed: list[tuple[np.ndarray, np.ndarray]] = []
        self.links: list[RigidLink] = []

    # ------------------------------------------------------------------ input
    def add_nodes(self, ids, coords) -> "ModelBuilder":
        """Add nodes; ``coords`` shape (n, 3) [m] (or (n, 2), z = 0)."""
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        xyz = np.atleast_2d(np.asarray(coords, dtype=float))
        if xyz.shape[1] == 2:
            xyz = np.column_stack([xyz, np.zeros(len(xyz))])
        if xyz.shape != (len(ids), 3):
            raise InputError(f"array 'coords' has shape {xyz.shape}, expected ({len(ids)}, 3)")
        if not np.all(np.isfinite(xyz)):
            raise InputError(f"node {int(ids[np.argmax(~np.isfinite(xyz).all(axis=1))])} has a non-finite coordinate")
        self._node_ids.append(ids)
        self._coords.append(xyz)
        return self

    def node_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Sorted node ids and their coordinates; duplicate ids raise InputError."""
        if not self._node_ids:
            return np.zeros(0, np.int64), np.zeros((0, 3))
        ids = np.concatenate(self._node_ids)
        xyz = np.concatenate(self._coords)
        order = np.argsort(ids, kind="stable")
        ids, xyz = ids[order], xyz[order]
        d = np.nonzero(np.diff(ids) == 0)[0]
        if d.size:
            raise InputError(f"node {int(ids[d[0]])} is defined twice")
        return ids, xyz

    def coordinates(self, node_ids) -> np.ndarray:
        """Coordinates of node ids, shape (..., 3)."""
        ids, xyz = self.node_table()
        q = np.asarray(node_ids, dtype=np.int64)
        pos = np.clip(np.searchsorted(ids, q), 0, max(len(ids) - 1, 0))
        bad = (len(ids) == 0) | (ids[pos] != q)
        if np.any(bad):
            raise InputError(f"node {int(q[bad].ravel()[0])} is used but not defined")
        return xyz[pos]

    def add_block(self, block: ElementBlock) -> "ModelBuilder":
        self.blocks.append(block)
        return self

    def fix(self, node_ids, components=(0, 1, 2, 3, 4, 5)) -> "ModelBuilder":
        """Fix components (0..5 = T1..R3) of nodes."""
        n = np.atleast_1d(np.asarray(node_ids, dtype=np.int64))
        self._fixed.append((n, np.atleast_1d(np.asarray(components, dtype=np.int64))))
        return self

    def add_rigid_link(self, master: int, slaves, components=(0, 1, 2, 3, 4, 5)) -> "ModelBuilder":
        self.links.append(RigidLink(int(master), tuple(int(s) for s in np.atleast_1d(slaves)), tuple(components)))
        return self

    # ------------------------------------------------------------------ build
    def build(self, parameters: Sequence[ParameterSpec] | None = None, *, autospc: bool = True) -> Model:
        """Number the DOFs, apply constraints, group pieces by substructure, map parameters.

        Parameters
        ----------
        parameters : sequence of ParameterSpec, optional
            The model's parameters; an empty sequence for none. Default (None): a stiffness factor
            ``K_<sub>`` and a mass factor ``M_<sub>`` for every substructure that has stiffness or
            mass (:meth:`factor_specs`). The strings "factors" and "none" of earlier versions
            still mean None and (), with a DeprecationWarning.
        autospc : bool
            Remove free DOFs that carry neither stiffness nor mass (as Nastran's AUTOSPC).
        """
        ids, xyz = self.node_table()
        if not self.blocks:
            raise ModelError("the model has no elements")
        codes_per_block = self._dof_codes(ids)
        raw, free, T = self._numbering(ids, xyz, codes_per_block)
        table, subs = self._element_table()
        k_pieces, m_pieces, props, projector = self._pieces(raw, codes_per_block, table.substructure, subs, T)
        if autospc:
            T, free, k_pieces, m_pieces = _autospc(ids, raw, free, T, k_pieces, m_pieces, projector)
        dofmap = DofMap(ids, xyz, raw, free, sp.csr_matrix(T))
        params, terms = self._parameters(parameters, subs, k_pieces, m_pieces, props)
        return Model(dofmap, k_pieces, m_pieces, tuple(params), tuple(terms), subs, table, self.name)

    def _dof_codes(self, ids: np.ndarray) -> list[np.ndarray]:
        """Raw DOF codes 6 * node_index + component of every element DOF, one array per block."""
        codes_per_block = []
        for b in self.blocks:
            ni = np.searchsorted(ids, b.nodes)
            ni = np.clip(ni, 0, len(ids) - 1)
            bad = ids[ni] != b.nodes
            if np.any(bad):
                r = np.argwhere(bad)[0]
                raise InputError(
                    f"{b.kind} element {int(b.element_ids[r[0]])} uses node {int(b.nodes[tuple(r)])}, which is not defined"
                )
            codes_per_block.append(6 * ni[:, b.dof_node] + b.dof_comp[None, :])
        return codes_per_block

    def _numbering(self, ids, xyz, codes_per_block):
        """Raw DOFs (used by an element or a rigid link), the free ones and the constraint map T."""
        used = [c.ravel() for c in codes_per_block]
        idx = {int(v): i for i, v in enumerate(ids)}
        for link in self.links:
            if link.master not in idx:
                raise InputError(f"rigid link: master node {link.master} does not exist")
            used.append(6 * idx[link.master] + np.arange(6))
        raw = np.unique(np.concatenate(used))
        fixed = []
        for n, comps in self._fixed:
            for nid in n:
                if int(nid) not in idx:
                    raise InputError(f"constraint on node {int(nid)}, which does not exist")
                fixed.extend(6 * idx[int(nid)] + comps)
        free, T = transformation(raw, ids, xyz, np.asarray(fixed, dtype=np.int64), self.links)
        return raw, free, T

    def _element_table(self) -> tuple[ElementTable, tuple]:
        """The element table and the substructure names (in order of first appearance)."""
        all_ids = np.concatenate([b.element_ids for b in self.blocks])
        kinds = np.concatenate([np.full(b.n_elem, b.kind, dtype=object) for b in self.blocks])
        groups = np.concatenate([b.group for b in self.blocks])
        subs = tuple(dict.fromkeys(str(g) for g in groups))
        sub_index = {s: i for i, s in enumerate(subs)}
        elem_sub = np.array([sub_index[str(g)] for g in groups], dtype=np.int64)
        nodes = tuple(row for b in self.blocks for row in b.nodes)
        for kind in dict.fromkeys(b.kind for b in self.blocks):
            kid = np.concatenate([b.element_ids for b in self.blocks if b.kind == kind])
            u, c = np.unique(kid, return_counts=True)
            if np.any(c > 1):
                raise InputError(f"{kind} element {int(u[c > 1][0])} is defined twice")
        return ElementTable(all_ids, kinds, elem_sub, nodes), subs

    def _pieces(self, raw, codes_per_block, elem_sub, subs, T):
        """The K and M pieces, the element properties per substructure, and the projector used."""
        # pieces: (substructure, kind, piece name) -> stacks (raw DOF indices); pieces built from the
        # same elements share one sparsity pattern (computed once, see _Projector)
        offsets = np.cumsum([0] + [b.n_elem for b in self.blocks])
        k_groups: dict[tuple, list] = {}
        m_groups: dict[tuple, list] = {}
        props: dict[tuple, list[np.ndarray]] = {}
        for bi, b in enumerate(self.blocks):
            dofs = np.searchsorted(raw, codes_per_block[bi])
            rows = np.arange(offsets[bi], offsets[bi + 1])
            bsub = elem_sub[rows]
            for s in np.unique(bsub):
                mask = bsub == s
                if mask.all():  # one substructure: no copies of the (large) element arrays
                    mask = slice(None)
                for store, mats in ((k_groups, b.k), (m_groups, b.m)):
                    for pname, a in mats.items():
                        st = ElementStack(rows[mask], dofs[mask], a[mask])
                        store.setdefault((int(s), b.kind, pname), []).append(((bi, int(s)), st))
                for prop, vals in b.properties.items():
                    props.setdefault((int(s), prop), []).append(np.asarray(vals)[mask])

        projector = _Projector(T)

        def make(store):
            out = []
            for (s, kind, pname), items in store.items():
                origin = tuple(o for o, _ in items)
                stacks = [st for _, st in items]
                st = concatenate(stacks) if len(stacks) > 1 else stacks[0]
                out.append(Piece(f"{subs[s]}/{kind}/{pname}", s, projector(origin, st), st))
            return tuple(out)

        return make(k_groups), make(m_groups), props, projector

    @staticmethod
    def factor_specs(subs, k_pieces, m_pieces) -> list[ParameterSpec]:
        """A stiffness factor ``K_<sub>`` and a mass factor ``M_<sub>`` per substructure with pieces."""
        specs = []
        for i, s in enumerate(subs):
            if any(p.substructure == i for p in k_pieces):
                specs.append(ParameterSpec(f"K_{s}", s, "stiffness_factor"))
            if any(p.substructure == i for p in m_pieces):
                specs.append(ParameterSpec(f"M_{s}", s, "mass_factor"))
        return specs

    def _parameters(self, parameters, subs, k_pieces, m_pieces, props):
        parameters = legacy_parameters(parameters, stacklevel=5)   # the caller of build()
        specs = self.factor_specs(subs, k_pieces, m_pieces) if parameters is None else list(parameters)
        params, terms = [], []
        for sp_ in specs:
            j = len(params)  # index of this spec's (first) parameter
            if hasattr(sp_, "make_terms"):  # multi-parameter specs (e.g. shell_parameters.OrthotropicParameterSpec)
                p_new, t_new = sp_.make_terms(subs, k_pieces, m_pieces, j, props)
                params.extend(p_new)
                terms.extend(t_new)
                continue
            if sp_.substructure not in subs:
                import difflib

                near = difflib.get_close_matches(sp_.substructure, list(subs), n=3)
                raise InputError(f"parameter '{sp_.name}': unknown substructure '{sp_.substructure}'"
                                 + (f"; did you mean {near}?" if near else ""))
            s = subs.index(sp_.substructure)
            matrix = sp_.matrix or ("M" if sp_.kind == "mass_factor" else "K")
            pieces = {"K": k_pieces, "M": m_pieces}[matrix]
            sel = [q for q, p in enumerate(pieces) if p.substructure == s
                   and (sp_.pieces is None or p.name.rsplit("/", 1)[-1] in sp_.pieces)]
            if not sel:
                raise InputError(f"parameter '{sp_.name}': substructure '{sp_.substructure}' has no "
                                 f"{matrix} piece{'' if sp_.pieces is None else ' named ' + str(sp_.pieces)}")
            if sp_.kind == "property":
                ref = sp_.reference
                if ref is None:
                    if sp_.property_name is None:
                        raise InputError(f"parameter '{sp_.name}': a property needs a reference or property_name")
                    vals = np.concatenate(props.get((s, sp_.property_name), [np.zeros(0)]))
                    if vals.size == 0:
                        raise InputError(f"parameter '{sp_.name}': no element of '{sp_.substructure}' has "
                                         f"property '{sp_.property_name}'")
                    if np.ptp(vals) > 1e-12 * np.abs(vals).max():
                        raise InputError(f"parameter '{sp_.name}': property '{sp_.property_name}' varies in "
                                         f"'{sp_.substructure}'; give a factor instead")
                    ref = float(vals[0])
                value = ref if sp_.value is None else sp_.value
            else:
                ref = 1.0
                value = 1.0 if sp_.value is None else sp_.value
            lo = sp_.lower if sp_.lower is not None else (value / 100 if value > 0 else value * 100 - 1)
            hi = sp_.upper if sp_.upper is not None else (value * 100 if value > 0 else value / 100 + 1)
            params.append(Parameter(sp_.name, float(value), float(lo), float(hi), sp_.kind, sp_.substructure, sp_.unit))
            terms.append(Term(matrix, np.asarray(sel), np.array([j]), np.array([ref]), np.array([sp_.exponent])))
        return params, terms


class _Projector:
    """Assembles element stacks straight into the free DOF space, u_raw = T u_free.

    Raw DOFs that are free (a single unit entry in their row of T) or fixed (an empty row) map by
    indexing; a stack touching a rigid-link slave falls back to T^T A T. Stacks built from the same
    elements (same ``origin``) share their sparsity pattern, computed once (one sort of the element
    entries); each stack is then one sparse product that sums its entries on the pattern's slots,
    and all its matrices share the pattern's index arrays.
    """

    def __init__(self, T: sp.csr_matrix):
        self.T = sp.csr_matrix(T)
        self.n_raw, self.n_free = T.shape
        nnz = np.diff(self.T.indptr)
        col = np.full(self.n_raw, -1, dtype=np.int64)
        one = nnz == 1
        first = self.T.indptr[:-1]
        simple = one.copy()
        simple[one] = self.T.data[first[one]] == 1.0
        col[simple] = self.T.indices[first[simple]]
        self.col = col
        self.complex = ~(simple | (nnz == 0))
        self._patterns: dict = {}

    def __call__(self, origin, st: ElementStack) -> sp.csr_matrix:
        if np.any(self.complex[st.dofs]):
            a = (self.T.T @ st.assemble(self.n_raw) @ self.T).tocsr()
            a.sum_duplicates()
            return a
        if origin not in self._patterns:
            self._patterns[origin] = self._pattern(st.dofs)
        pat = self._patterns[origin]
        packed = getattr(st, "packed", None)  # symmetric stacks stored as upper triangles
        if packed is not None:
            data = self._gather(pat, True) @ packed.reshape(-1)
        else:
            data = self._gather(pat, False) @ st.matrices.reshape(-1)
        return sp.csr_matrix((data, pat["indices"], pat["indptr"]), shape=(self.n_free, self.n_free))

    def _pattern(self, dofs: np.ndarray) -> dict:
        """Shared CSR pattern (``indices``, ``indptr``) of the stacks on ``dofs`` (n_elem, n_dof_e).

        Also keeps the 0/1 matrix that sums the element entries (flat index ``e n_dof_e**2 + i n_dof_e
        + j``) on each slot (``gather``, see :meth:`_gather`) and the slots of the diagonal (``diag``,
        in rows ``diag_row``).
        """
        fd = self.col[dofs]  # (n_elem, n_dof_e), -1 for fixed DOFs
        n_e, nd = fd.shape
        key = (fd[:, :, None] * self.n_free + fd[:, None, :]).reshape(-1)  # row-major slot of entry (e, i, j)
        if np.all(fd >= 0):
            order = np.argsort(key, kind="stable")  # stable: duplicates summed in element order
            ks = key[order]
        else:  # drop the entries on fixed DOFs
            pos = np.flatnonzero(((fd[:, :, None] >= 0) & (fd[:, None, :] >= 0)).reshape(-1))
            key = key[pos]
            order = np.argsort(key, kind="stable")
            ks = key[order]
            order = pos[order]
        new = np.ones(ks.shape[0], dtype=bool)
        np.not_equal(ks[1:], ks[:-1], out=new[1:])
        starts = np.flatnonzero(new)
        uk = ks[starts]
        # scipy's own index type, so that the pieces keep (share) these arrays instead of copying them
        idx_t = np.int32 if max(uk.shape[0], n_e * nd * nd, self.n_free) < 2**31 else np.int64
        rows = np.arange(self.n_free + 1, dtype=np.int64)
        indptr = np.searchsorted(uk, rows * self.n_free).astype(idx_t)  # slots are sorted by row, then column
        dpos = np.minimum(np.searchsorted(uk, rows[:-1] * (self.n_free + 1)), max(uk.shape[0] - 1, 0))
        on = uk[dpos] == rows[:-1] * (self.n_free + 1) if uk.shape[0] else np.zeros(self.n_free, dtype=bool)
        starts = np.append(starts, ks.shape[0]).astype(idx_t)
        gather = sp.csr_matrix((np.ones(ks.shape[0]), order.astype(idx_t), starts), shape=(uk.shape[0], n_e * nd * nd))
        return {"indices": np.remainder(uk, self.n_free).astype(idx_t), "indptr": indptr, "diag": dpos[on],
                "diag_row": np.flatnonzero(on), "shape": (n_e, nd), "gather": {False: gather}}

    @staticmethod
    def _gather(pat: dict, packed: bool) -> sp.csr_matrix:
        """0/1 matrix (nnz, n_values) summing a stack's values (full, or upper triangles when
        ``packed``, in element order) on each slot of the pattern: ``gather @ values.ravel()`` is
        the CSR data."""
        if packed not in pat["gather"]:
            full = pat["gather"][False]
            n_e, nd = pat["shape"]
            n_t = nd * (nd + 1) // 2
            tri = np.empty((nd, nd), dtype=np.int64)
            iu = np.triu_indices(nd)
            tri[iu] = tri[iu[1], iu[0]] = np.arange(n_t)
            where = (np.arange(n_e)[:, None] * n_t + tri.reshape(1, -1)).reshape(-1)  # of entry (e, i, j)
            cols = where[full.indices].astype(full.indices.dtype)
            pat["gather"][True] = sp.csr_matrix((full.data, cols, full.indptr), shape=(full.shape[0], n_e * n_t))
        return pat["gather"][packed]

    def abs_diagonal(self, a: sp.csr_matrix) -> np.ndarray:
        """``|diag(a)|`` of a matrix this projector returned (read off its pattern's diagonal slots)."""
        for pat in self._patterns.values():
            ind = pat["indices"]
            if a.indptr is pat["indptr"] and (a.indices is ind or a.indices.base is ind) and a.nnz == ind.shape[0]:
                out = np.zeros(self.n_free)
                out[pat["diag_row"]] = np.abs(a.data[pat["diag"]])
                return out
        return np.abs(a.diagonal())


def _autospc(ids, raw, free, T, k_pieces, m_pieces, projector):
    """Drop the free DOFs that carry neither stiffness nor mass (as Nastran's AUTOSPC)."""
    dk = np.zeros(T.shape[1])
    for p in k_pieces + m_pieces:
        dk += projector.abs_diagonal(p.matrix)
    keep = np.nonzero(dk > 0)[0]
    if keep.size < T.shape[1]:
        labels = np.column_stack([ids[raw[free] // 6], raw[free] % 6 + 1])
        dropped = labels[dk <= 0]
        log.info("AUTOSPC: %d DOF without stiffness or mass removed (first: node %d C%d)",
                 len(dropped), dropped[0, 0], dropped[0, 1])
        T = T[:, keep].tocsr()
        free = free[keep]
        k_pieces = tuple(Piece(p.name, p.substructure, p.matrix[keep][:, keep].tocsr(), p.stack) for p in k_pieces)
        m_pieces = tuple(Piece(p.name, p.substructure, p.matrix[keep][:, keep].tocsr(), p.stack) for p in m_pieces)
    return T, free, k_pieces, m_pieces
