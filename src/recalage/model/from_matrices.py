"""A :class:`Model` from assembled matrices: one stiffness piece (and optionally mass piece) per substructure.

For users whose FE code exports matrices (Matrix Market, MATLAB, .npz) rather than a deck: each
piece is a substructure's contribution in the full DOF space, K(k) = K0 + sum_s theta_s K_s and
M(k) = M0 + sum_s theta_s M_s, with factors ``K_<sub>`` and ``M_<sub>``. DOF labels (node,
component) let sensors refer to DOFs; without them DOF i (0-based) is labelled (node i + 1, T1),
so a 1-based measured-DOF index is directly a node id. Node coordinates are placeholders (zeros).
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..fe.dofs import DofMap
from .builder import ParameterSpec, legacy_parameters
from .model import Model, Piece
from .parameters import Parameter, Term


def _checked_csr(name: str, a, n: int | None, source: str | None = None) -> sp.csr_matrix:
    try:
        return _as_csr(name, a, n)
    except InputError as exc:
        raise InputError(str(exc), source=source) if source else exc from None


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


DENSE_CHECK = 2000  # up to this many DOF the definiteness checks are exact (a dense eigen/Cholesky: < 1 s)


def semidefinite_violation(a: sp.csr_matrix, dof_name=None) -> str | None:
    """Why the symmetric ``a`` is not positive semi-definite, or None.

    Necessary checks at any size, O(nnz): no negative diagonal entry, every 2 x 2 principal minor
    ``a_ii a_jj - a_ij^2`` non-negative (to round-off); up to :data:`DENSE_CHECK` DOF, the smallest
    eigenvalue. ``dof_name(i)`` names the 0-based DOF ``i`` in the message.

    >>> semidefinite_violation(sp.csr_matrix(np.array([[2.0, -1.0], [-1.0, 2.0]]))) is None
    True
    >>> semidefinite_violation(sp.csr_matrix(np.array([[1.0, 3.0], [3.0, 1.0]])))
    'entry (DOF 1, DOF 2) = 3 exceeds sqrt(a_ii a_jj) = 1'
    """
    name = dof_name or (lambda i: f"DOF {i + 1}")
    if not a.nnz:
        return None
    scale = abs(a).max()
    d = a.diagonal()
    i = int(np.argmin(d))
    if d[i] < -1e-12 * scale:
        return f"diagonal entry {d[i]:.4g} at {name(i)}"
    coo = a.tocoo()
    off = coo.row < coo.col
    r, c, v = coo.row[off], coo.col[off], coo.data[off] / scale  # scaled: no overflow at 1e200
    dd = np.clip(d / scale, 0.0, None)
    excess = v * v - dd[r] * dd[c] * (1 + 1e-8) - 1e-24
    if np.any(excess > 0):
        k = int(np.argmax(excess))
        return (f"entry ({name(int(r[k]))}, {name(int(c[k]))}) = {v[k] * scale:.4g} exceeds sqrt(a_ii a_jj) = "
                f"{np.sqrt(dd[r[k]] * dd[c[k]]) * scale:.4g}")
    if a.shape[0] <= DENSE_CHECK:
        w = np.linalg.eigvalsh(a.toarray() / scale)[0]
        if w < -1e-8:
            return f"its smallest eigenvalue is {w * scale:.4g} (largest entry {scale:.4g})"
    return None


def _check_dissipative(name: str, a: sp.csr_matrix, source=None) -> None:
    """A damping matrix must not create energy: positive semi-definite (:func:`semidefinite_violation`)."""
    why = semidefinite_violation(a)
    if why:
        raise InputError(f"matrix '{name}' is not positive semi-definite (a damping matrix dissipates energy): {why}",
                         source=source)


def _check_definite(K: sp.csr_matrix, M: sp.csr_matrix, k_pieces: dict, m_pieces: dict, dof_name, sources) -> None:
    """K and M positive semi-definite and K + s M positive definite (else the eigensolver fails later,
    naming no file): an InputError naming the matrix (its file when ``sources`` has it) and the DOF."""
    files = ", ".join(dict.fromkeys(Path(str(v)).name for v in sources.values())) if sources else ""
    for fam, whole, pieces in (("K", K, k_pieces), ("M", M, m_pieces)):
        why = semidefinite_violation(whole, dof_name)
        if not why:
            continue
        for label, a in pieces.items():  # the piece at fault, when one is (its file)
            w = semidefinite_violation(a, dof_name)
            if w:
                raise InputError(f"{'stiffness' if fam == 'K' else 'mass'} matrix '{label}' is not positive "
                                 f"semi-definite: {w}", source=(sources or {}).get(label))
        raise InputError(f"the assembled {'stiffness' if fam == 'K' else 'mass'} matrix is not positive "
                         f"semi-definite: {why}" + (f" (files: {files})" if files else ""))
    null = np.flatnonzero((K.diagonal() <= 0) & (M.diagonal() <= 0))
    if null.size:
        raise InputError(f"{dof_name(int(null[0]))} has neither stiffness nor mass in any matrix ({null.size} such "
                         "DOF): K - sigma M is singular (a mechanism); remove the DOF or give it stiffness"
                         + (f" (files: {files})" if files else ""))
    n = K.shape[0]
    if n <= DENSE_CHECK:
        import scipy.linalg as sla

        s = (2 * np.pi * 0.1) ** 2  # the eigensolver's default shift
        try:
            sla.cho_factor((K + s * M).toarray())
        except np.linalg.LinAlgError:
            raise InputError("K + s M is singular to round-off (s = (2 pi 0.1 Hz)^2): a mechanism (DOFs with neither "
                             "stiffness to the supports nor mass) or matrices of very different scales"
                             + (f" (files: {files})" if files else "")) from None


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


def _pieces(families: dict[str, tuple[dict, object]]) -> tuple[list[str], dict[str, list]]:
    """(substructures, family -> Pieces) of family ("K", "M", "C", "D") -> ({substructure: matrix},
    fixed part or None): one piece per substructure and family, the fixed parts in substructure "fixed"."""
    any_fixed = any(f is not None for _, f in families.values())
    subs = list(dict.fromkeys([s for dd, _ in families.values() for s in dd] + (["fixed"] if any_fixed else [])))
    idx = {s: i for i, s in enumerate(subs)}
    pieces = {}
    for fam, (dd, fixed) in families.items():
        pieces[fam] = [Piece(f"{s}/matrix/{fam}", idx[s], a) for s, a in dd.items()]
        if fixed is not None:
            pieces[fam].append(Piece(f"fixed/matrix/{fam}", idx["fixed"], fixed))
    return subs, pieces


def _default_specs(K: dict, M: dict, whole_mass: bool, damp: dict) -> list[ParameterSpec]:
    """``K_<sub>``, ``M_<sub>`` (not for a whole mass matrix), ``c_<sub>``/``d_<sub>`` (bounds [0.1, 10])."""
    return ([ParameterSpec(f"K_{s}", s, "stiffness_factor") for s in K]
            + ([] if whole_mass else [ParameterSpec(f"M_{s}", s, "mass_factor") for s in M])
            + [ParameterSpec(f"{fam.lower()}_{s}", s, "stiffness_factor", matrix=fam, lower=0.1, upper=10.0)
               for fam, (dd, _) in damp.items() for s in dd])


def _factor_parameters(specs, pieces: dict[str, list], subs: list[str]) -> tuple[list, list]:
    """(Parameters, Terms) of factor specs, each on the non-fixed pieces of its substructure and family."""
    params, terms = [], []
    for j, spec in enumerate(specs):
        if spec.kind not in ("stiffness_factor", "mass_factor"):
            raise InputError(f"parameter '{spec.name}': a matrix model takes factors only, not '{spec.kind}'")
        fam = spec.matrix or ("K" if spec.kind == "stiffness_factor" else "M")
        if fam not in ("K", "M", "C", "D"):
            raise InputError(f"parameter '{spec.name}': matrix '{fam}' is not K, M, C or D")
        sel = [q for q, p in enumerate(pieces[fam]) if subs[p.substructure] == spec.substructure and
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
    return params, terms


def model_from_matrices(k_pieces: Mapping[str, object], m_pieces=None, *, dof_labels=None, k0=None, m0=None,
                        parameters=None, name: str = "", c_pieces=None, d_pieces=None, c0=None,
                        d0=None, sources=None) -> Model:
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
    sources : mapping of str to str, optional
        The file each matrix came from, by label (``"K <sub>"``, ``"M <sub>"`` or ``"M"``, ``"K0"``,
        ``"M0"``, ``"C <sub>"`` or ``"C"``, ``"C0"``, same for D): errors about a matrix name its file.

    The matrices are checked: real, square, one size, finite, symmetric; K, M and each damping
    matrix positive semi-definite (entry by entry; exactly up to 2,000 DOF) and K + s M positive
    definite up to 2,000 DOF (no mechanism); an :class:`InputError` names the matrix and the DOF.

    Returns
    -------
    Model
        No element table (local maps are per substructure).
    """
    if not isinstance(k_pieces, Mapping) or not k_pieces:
        raise InputError("k_pieces must be a non-empty mapping substructure -> matrix")
    sources = {str(k): str(v) for k, v in (sources or {}).items()}
    n = None

    def _as_csr(label, a, n):  # the matrix's checks, an error naming its file when known
        return _checked_csr(label, a, n, sources.get(label))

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
            label = fam if s == "damping" and not isinstance(pieces, Mapping) else f"{fam} {s}"
            _check_dissipative(label, a, sources.get(label))
        damp[fam] = (dd, None if fixed is None else _as_csr(f"{fam}0", fixed, n))
    subs, pieces = _pieces({"K": (K, fixed_k), "M": (M, fixed_m), **damp})
    kp, mp, dp = pieces["K"], pieces["M"], {fam: pieces[fam] for fam in ("C", "D")}
    dofmap = dof_map_from_labels(n, dof_labels)
    lab = dofmap.free_labels()

    def dof_name(i):
        node, comp = lab[i]
        return f"DOF {i + 1} (node {int(node)}, {'T1 T2 T3 R1 R2 R3'.split()[int(comp)]})"

    k_all = {**{f"K {s}": a for s, a in K.items()}, **({"K0": fixed_k} if fixed_k is not None else {})}
    m_all = ({"M": M["mass"]} if whole_mass else {f"M {s}": a for s, a in M.items()})
    if fixed_m is not None:
        m_all["M0"] = fixed_m
    _check_definite(sum(k_all.values()), sum(m_all.values()), k_all, m_all, dof_name, sources)
    parameters = legacy_parameters(parameters)
    specs = _default_specs(K, M, whole_mass, damp) if parameters is None else list(parameters)
    params, terms = _factor_parameters(specs, {"K": kp, "M": mp, **dp}, subs)
    return Model(dofmap, tuple(kp), tuple(mp), tuple(params), tuple(terms), tuple(subs), None, name,
                 c_pieces=tuple(dp["C"]), d_pieces=tuple(dp["D"]))
