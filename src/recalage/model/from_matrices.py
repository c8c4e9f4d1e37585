"""A :class:`Model` from assembled matrices: one stiffness piece (and optionally mass piece) per substructure.

For users whose FE code exports matrices (Matrix Market, MATLAB, .npz) rather than a deck: each
piece is a substructure's contribution in the full DOF space, K(k) = K0 + sum_s theta_s K_s and
M(k) = M0 + sum_s theta_s M_s, with factors ``K_<sub>`` and ``M_<sub>``. DOF labels (node,
component) let sensors refer to DOFs; without them DOF i (0-based) is labelled (node i + 1, T1),
so a 1-based measured-DOF index is directly a node id. Node coordinates are placeholders (zeros).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..fe.dofs import DofMap
from .builder import ParameterSpec, legacy_parameters
from .model import Model, Piece
from .parameters import Parameter, Term


def _as_csr(name: str, a, n: int | None) -> sp.csr_matrix:
    if sp.issparse(a):
        m = sp.csr_matrix(a, dtype=float)
    else:
        arr = np.asarray(a)
        if arr.dtype.kind not in "fiu":
            raise InputError(f"matrix '{name}' is not real (dtype {arr.dtype})")
        m = sp.csr_matrix(arr.astype(float))
    if m.ndim != 2 or m.shape[0] != m.shape[1]:
        raise InputError(f"matrix '{name}' has shape {m.shape}, expected square")
    if n is not None and m.shape != (n, n):
        raise InputError(f"matrix '{name}' has shape {m.shape}, expected ({n}, {n}) like the others")
    if m.nnz and not np.all(np.isfinite(m.data)):
        raise InputError(f"matrix '{name}' has a non-finite entry")
    d = abs(m - m.T)
    scale = abs(m).max() if m.nnz else 0.0
    if d.nnz and d.max() > 1e-8 * max(scale, 1e-300):
        raise InputError(f"matrix '{name}' is not symmetric (largest |A - A^T| = {d.max():.3g})")
    m = ((m + m.T) * 0.5).tocsr()
    m.sum_duplicates()
    m.eliminate_zeros()
    return m


def _check_dissipative(name: str, a: sp.csr_matrix) -> None:
    """A damping matrix must not create energy: no negative diagonal entry, and (up to 2000 DOF,
    where a dense check is cheap) no negative eigenvalue below round-off."""
    if not a.nnz:
        return
    scale = abs(a).max()
    if np.any(a.diagonal() < -1e-12 * scale) or (
            a.shape[0] <= 2000 and np.linalg.eigvalsh(a.toarray())[0] < -1e-8 * scale):
        raise InputError(f"matrix '{name}' is not positive semi-definite: a damping matrix dissipates energy")


def dof_map_from_labels(n: int, dof_labels=None) -> DofMap:
    """DofMap of a matrix model: labels (n, 2) = (node id, component 0..5); T a permutation (identity when sorted)."""
    if dof_labels is None:
        lab = np.column_stack([np.arange(1, n + 1), np.zeros(n, np.int64)])
    else:
        lab = np.asarray(dof_labels)
        if lab.shape != (n, 2) or lab.dtype.kind not in "iuf" or (lab.dtype.kind == "f" and
                                                                 np.any(lab != np.round(lab))):
            raise InputError(f"DOF labels must be an integer array of shape ({n}, 2) (node, component), "
                             f"got shape {lab.shape}")
        lab = lab.astype(np.int64)
    if np.any((lab[:, 1] < 0) | (lab[:, 1] > 5)):
        raise InputError(f"DOF label component {int(lab[np.argmax((lab[:, 1] < 0) | (lab[:, 1] > 5)), 1])} "
                         "is not 0..5 (T1..R3)")
    nodes, inv = np.unique(lab[:, 0], return_inverse=True)
    codes = 6 * inv + lab[:, 1]
    raw, first, counts = np.unique(codes, return_index=True, return_counts=True)
    if np.any(counts > 1):
        c = raw[counts > 1][0]
        raise InputError(f"DOF label (node {int(nodes[c // 6])}, component {int(c % 6)}) is used twice")
    free = np.searchsorted(raw, codes)
    T = sp.csr_matrix((np.ones(n), (free, np.arange(n))), shape=(n, n))
    return DofMap(nodes, np.zeros((len(nodes), 3)), raw, free, T)


def model_from_matrices(k_pieces: Mapping[str, object], m_pieces=None, *, dof_labels=None, k0=None, m0=None,
                        parameters=None, name: str = "", c_pieces=None, d_pieces=None, c0=None,
                        d0=None) -> Model:
    """Affine model from matrix pieces.

    Parameters
    ----------
    k_pieces : mapping of str to sparse or array, each (n, n)
        Stiffness contribution of each substructure [N/m].
    m_pieces : mapping of str to matrix, or one matrix, optional
        Mass per substructure (keys may repeat those of ``k_pieces`` or add new ones), or the whole
        mass matrix (then it is a fixed piece of a substructure ``"mass"`` with no parameter).
    dof_labels : array_like, shape (n, 2), optional
        (node id, component 0..5) of each DOF.
    k0, m0 : matrix, optional
        Fixed parts that no parameter scales (substructure ``"fixed"``).
    parameters : sequence of ParameterSpec, optional
        Specs of kind ``stiffness_factor`` or ``mass_factor`` (names, values, bounds); an empty
        sequence for none. Default (None): ``K_<sub>`` for every K piece and ``M_<sub>`` for every
        M piece of a dict, and ``c_<sub>`` / ``d_<sub>`` for every damping piece (bounds [0.1, 10];
        a whole damping matrix is substructure ``"damping"``, with its factor: the damping is what a
        test corrects most). A spec with ``matrix="C"`` or ``"D"`` is a factor on that damping piece
        (with a list, damping pieces no spec names keep their values). The strings "factors" and
        "none" (deprecated) mean None and ().
    name : str
    c_pieces, d_pieces : mapping of str to matrix, or one matrix, optional
        Viscous damping C [N s/m] and structural damping D [N/m] (the imaginary part of the
        complex stiffness, e.g. Nastran's K4 or G K) per substructure, or whole.
    c0, d0 : matrix, optional
        Fixed damping parts (substructure ``"fixed"``).

    Returns
    -------
    Model
        No element table (local maps are per substructure).
    """
    if not isinstance(k_pieces, Mapping) or not k_pieces:
        raise InputError("k_pieces must be a non-empty mapping substructure -> matrix")
    n = None
    K: dict[str, sp.csr_matrix] = {}
    for s, a in k_pieces.items():
        K[str(s)] = _as_csr(f"K {s}", a, n)
        n = K[str(s)].shape[0]
    M: dict[str, sp.csr_matrix] = {}
    whole_mass = m_pieces is not None and not isinstance(m_pieces, Mapping)
    if whole_mass:
        M["mass"] = _as_csr("M", m_pieces, n)
    elif m_pieces is not None:
        for s, a in m_pieces.items():
            M[str(s)] = _as_csr(f"M {s}", a, n)
    fixed_k = _as_csr("K0", k0, n) if k0 is not None else None
    fixed_m = _as_csr("M0", m0, n) if m0 is not None else None
    if not M and fixed_m is None:
        raise InputError("a mass matrix is needed (m_pieces or m0)")
    damp = {}
    for fam, pieces, fixed in (("C", c_pieces, c0), ("D", d_pieces, d0)):
        if pieces is None:
            dd = {}
        elif isinstance(pieces, Mapping):
            if not pieces:
                raise InputError(f"{fam.lower()}_pieces is an empty mapping")
            dd = {str(s): _as_csr(f"{fam} {s}", a, n) for s, a in pieces.items()}
        else:
            dd = {"damping": _as_csr(fam, pieces, n)}
        for s, a in dd.items():
            _check_dissipative(f"{fam} {s}", a)
        damp[fam] = (dd, None if fixed is None else _as_csr(f"{fam}0", fixed, n))
    any_fixed = fixed_k is not None or fixed_m is not None or any(f is not None for _, f in damp.values())
    subs = list(dict.fromkeys(list(K) + list(M) + [s for dd, _ in damp.values() for s in dd]
                              + (["fixed"] if any_fixed else [])))
    idx = {s: i for i, s in enumerate(subs)}
    kp = [Piece(f"{s}/matrix/K", idx[s], a) for s, a in K.items()]
    mp = [Piece(f"{s}/matrix/M", idx[s], a) for s, a in M.items()]
    if fixed_k is not None:
        kp.append(Piece("fixed/matrix/K", idx["fixed"], fixed_k))
    if fixed_m is not None:
        mp.append(Piece("fixed/matrix/M", idx["fixed"], fixed_m))
    dp = {}
    for fam, (dd, fixed) in damp.items():
        dp[fam] = [Piece(f"{s}/matrix/{fam}", idx[s], a) for s, a in dd.items()]
        if fixed is not None:
            dp[fam].append(Piece(f"fixed/matrix/{fam}", idx["fixed"], fixed))
    dofmap = dof_map_from_labels(n, dof_labels)
    parameters = legacy_parameters(parameters)
    if parameters is None:
        specs = ([ParameterSpec(f"K_{s}", s, "stiffness_factor") for s in K]
                 + ([] if whole_mass else [ParameterSpec(f"M_{s}", s, "mass_factor") for s in M])
                 + [ParameterSpec(f"{fam.lower()}_{s}", s, "stiffness_factor", matrix=fam, lower=0.1, upper=10.0)
                    for fam, (dd, _) in damp.items() for s in dd])
    else:
        specs = list(parameters)
    params, terms = [], []
    for j, spec in enumerate(specs):
        if spec.kind not in ("stiffness_factor", "mass_factor"):
            raise InputError(f"parameter '{spec.name}': a matrix model takes factors only, not '{spec.kind}'")
        fam = spec.matrix or ("K" if spec.kind == "stiffness_factor" else "M")
        if fam not in ("K", "M", "C", "D"):
            raise InputError(f"parameter '{spec.name}': matrix '{fam}' is not K, M, C or D")
        pieces = {"K": kp, "M": mp, **dp}[fam]
        sel = [q for q, p in enumerate(pieces) if subs[p.substructure] == spec.substructure and
               not p.name.startswith("fixed/")]
        if not sel:
            import difflib

            near = difflib.get_close_matches(spec.substructure, subs, n=3)
            raise InputError(f"parameter '{spec.name}': substructure '{spec.substructure}' has no "
                             f"{fam} piece" + (f"; did you mean {near}?" if near else ""))
        v = 1.0 if spec.value is None else float(spec.value)
        lo = v / 100 if spec.lower is None else float(spec.lower)
        hi = v * 100 if spec.upper is None else float(spec.upper)
        params.append(Parameter(spec.name, v, lo, hi, spec.kind, spec.substructure, spec.unit))
        terms.append(Term(fam, np.asarray(sel), np.array([j]), np.array([1.0]), np.array([spec.exponent])))
    return Model(dofmap, tuple(kp), tuple(mp), tuple(params), tuple(terms), tuple(subs), None, name,
                 c_pieces=tuple(dp["C"]), d_pieces=tuple(dp["D"]))
