"""Matrices and measured data from files: Matrix Market, .npz, MATLAB .mat, .npy, CSV.

- :func:`read_matrix`: one sparse matrix from ``.mtx`` (:func:`scipy.io.mmread`), ``.npz``
  (:func:`scipy.sparse.save_npz` files, or arrays: a dense ``K``/first array, or COO ``row``,
  ``col``, ``data``, ``shape``), ``.mat`` (:func:`scipy.io.loadmat`; ``name`` selects the
  variable) or ``.npy`` (dense).
- :func:`read_array`: a dense array from ``.npy``, ``.npz``, ``.mat`` or a CSV/whitespace text file
  (one header line allowed, ``#`` comments), with errors naming the file and line.
- :func:`load_matrix_model`: a :class:`~recalage.model.Model` from K (and M, and the damping C
  and D, whole or per substructure) pieces given by path.
- :func:`sensors_from_dofs`: sensors on model DOFs given by 1-based indices (as in MATLAB files)
  or by (node, component) labels.
- :func:`read_modal_arrays`: measured frequencies [Hz] and shapes (sensors x modes) as ModalData.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping

import numpy as np
import scipy.sparse as sp

from ..errors import InputError, shown
from ..fe.dofs import COMPONENT_NAMES
from ..measurement import ModalData, Sensors
from ..model.from_matrices import model_from_matrices

MATRIX_SUFFIXES = (".mtx", ".npz", ".mat", ".npy")


def _spec(path) -> tuple[Path, str | None]:
    """``"file.mat:K1"`` or ``("file.mat", "K1")`` -> (path, variable name)."""
    if isinstance(path, (tuple, list)):
        return Path(path[0]), (None if len(path) < 2 or path[1] is None else str(path[1]))
    s = str(path)
    if ":" in s and not Path(s).is_file():
        head, tail = s.rsplit(":", 1)
        if Path(head).suffix.lower() in (".mat", ".npz") and tail and "/" not in tail and "\\" not in tail:
            return Path(head), tail
    return Path(s), None


def _existing(path, name: str | None) -> tuple[Path, str | None, str]:
    """(path, variable name, lower-case suffix) of an input file that must exist."""
    p, var = _spec(path)
    if not p.is_file():
        raise InputError("file does not exist", source=str(p))
    return p, name or var, p.suffix.lower()


def _loadmat(p: Path) -> dict:
    import scipy.io

    try:
        d = scipy.io.loadmat(str(p))
    except NotImplementedError:
        raise InputError("MATLAB v7.3 (HDF5) files are not supported; save with -v7", source=str(p)) from None
    except Exception as exc:
        raise InputError(f"cannot read the MATLAB file: {exc}", source=str(p)) from None
    return {k: v for k, v in d.items() if not k.startswith("__")}


def _pick(d: Mapping, name: str | None, p: Path, what: str):
    if name is not None:
        if name not in d:
            import difflib

            near = difflib.get_close_matches(name, list(d), n=3, cutoff=0.4)
            raise InputError(f"no variable '{name}' in the file" + (f"; did you mean {near}?" if near else "")
                             + f" (it has {sorted(d)})", source=str(p))
        return d[name]
    if len(d) != 1:
        raise InputError(f"the file holds {sorted(d)}; name the {what} variable ('file:NAME')", source=str(p))
    return next(iter(d.values()))


def _check_index_arrays(p: Path) -> None:
    """The index arrays of a sparse npz (``save_npz``'s indices/indptr/row/col/offsets, or COO row/col/shape)
    must hold integers: scipy casts floats and complex numbers to int silently (index 2.5 read as 2)."""
    try:
        with np.load(str(p), allow_pickle=False) as z:
            keys = set(z.files)
            if not ("format" in keys or {"row", "col", "data", "shape"} <= keys):
                return
            for k in ("indices", "indptr", "row", "col", "offsets", "shape"):
                v = z[k] if k in keys else None
                if v is None or v.dtype.kind in "iu":
                    continue
                ok = v.dtype.kind == "f" and bool(np.all(np.isfinite(v))) and bool(np.all(v == np.round(v)))
                if not ok:
                    raise InputError(f"sparse matrix array '{k}' holds {v.dtype} values that are not integers "
                                     "(a damaged file?)", source=str(p))
    except InputError:
        raise
    except Exception:  # unreadable: the reader below names what is wrong
        return


def read_matrix(path, name: str | None = None) -> sp.csr_matrix:
    """A sparse matrix from a file (see the module docstring); ``path`` may be ``"file.mat:NAME"``."""
    p, name, suf = _existing(path, name)
    try:
        if suf == ".mtx":
            a = read_matrix_market(p)
        elif suf == ".npz":
            bad_sparse = None
            if name is None:
                _check_index_arrays(p)
            try:
                a = sp.load_npz(str(p)) if name is None else None
            except (ValueError, KeyError, OSError, TypeError, IndexError) as exc:
                a, bad_sparse = None, exc
            if a is not None and a.format in ("csr", "csc", "bsr"):
                # indices and pointers checked before any C routine walks them (a corrupt file crashed the process)
                a.check_format(full_check=True)
            if a is None:
                with np.load(str(p), allow_pickle=False) as z:
                    d = {k: z[k] for k in z.files}
                if bad_sparse is not None and "format" in d:  # a scipy.sparse.save_npz file, damaged
                    raise InputError(f"cannot read the sparse matrix: {shown(str(bad_sparse), 100)}", source=str(p))
                if {"row", "col", "data", "shape"} <= set(d) and name is None:
                    a = sp.coo_matrix((d["data"], (d["row"], d["col"])), shape=tuple(int(x) for x in d["shape"]))
                else:
                    a = _pick(d, name, p, "matrix")
        elif suf == ".mat":
            a = _pick(_loadmat(p), name, p, "matrix")
        elif suf == ".npy":
            a = np.load(str(p), allow_pickle=False)
        else:
            raise InputError(f"unknown matrix format '{suf}' (use {', '.join(MATRIX_SUFFIXES)})", source=str(p))
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"cannot read the matrix: {exc}", source=str(p)) from None
    if not sp.issparse(a):
        a = np.asarray(a)
        if a.dtype.kind not in "fiu" or a.ndim != 2:
            raise InputError(f"the matrix must be a real 2D array, got {a.dtype} {a.shape}", source=str(p))
    elif a.dtype.kind not in "fiub":
        raise InputError(f"the matrix must hold real numbers, got {a.dtype}", source=str(p))
    m = sp.csr_matrix(a, dtype=float)
    if m.shape[0] != m.shape[1]:
        raise InputError(f"the matrix has shape {m.shape}, expected square", source=str(p))
    if m.nnz and not np.all(np.isfinite(m.data)):
        raise InputError("the matrix has a non-finite entry (NaN or inf)", source=str(p))
    return m


_MM_FIELDS = ("real", "integer", "pattern")
_MM_SYMMETRY = ("general", "symmetric", "skew-symmetric")


def read_matrix_market(path) -> sp.coo_matrix:
    """A real Matrix Market file (coordinate or array; general, symmetric or skew-symmetric), checked entry by entry.

    recalage's own reader: scipy's C++ reader crashes the process on some malformed files. Every
    entry is checked (indices within the declared size, as many entries as declared, finite
    numbers); an error names the file and the line.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {getattr(exc, 'strerror', None) or exc.__class__.__name__} (expected ASCII "
                         "Matrix Market)", source=str(p)) from None
    lines = text.splitlines()
    head = lines[0].lower().split() if lines else []
    if len(head) != 5 or head[0] != "%%matrixmarket" or head[1] != "matrix" or head[2] not in ("coordinate", "array") \
            or head[3] not in _MM_FIELDS or head[4] not in _MM_SYMMETRY:
        raise InputError("expected a header '%%MatrixMarket matrix coordinate|array real|integer|pattern "
                         "general|symmetric|skew-symmetric' (complex matrices are refused)", source=str(p), line=1)
    layout, field, symmetry = head[2:]
    body = [(i + 1, ln.split()) for i, ln in enumerate(lines) if i and ln.strip() and not ln.lstrip().startswith("%")]
    if not body:
        raise InputError("no size line", source=str(p))
    ln0, size = body[0]
    want = 3 if layout == "coordinate" else 2
    try:
        dims = [int(t) for t in size]
    except ValueError:
        dims = []
    if len(dims) != want or min(dims) < 0 or dims[0] == 0 or dims[1] == 0:
        raise InputError(f"the size line must hold {want} non-negative integers (rows, columns"
                         f"{', entries' if want == 3 else ''})", source=str(p), line=ln0)
    nr, nc = dims[0], dims[1]
    entries = body[1:]
    if layout == "array":
        n_expected = nr * nc if symmetry == "general" else (nr * (nr + 1) // 2 if symmetry == "symmetric"
                                                            else nr * (nr - 1) // 2)
    else:
        n_expected = dims[2]
    if len(entries) != n_expected:
        raise InputError(f"{len(entries)} entries, the size line declares {n_expected}", source=str(p),
                         line=entries[-1][0] if entries else ln0)
    if symmetry != "general" and nr != nc:
        raise InputError(f"a {symmetry} matrix must be square, declared {nr} x {nc}", source=str(p), line=ln0)
    rows, cols, vals = [], [], []
    per = (2 if field == "pattern" else 3) if layout == "coordinate" else 1
    for ln, toks in entries:
        if len(toks) != per:
            raise InputError(f"expected {per} value(s) on the line, got {len(toks)}", source=str(p), line=ln)
        try:
            v = 1.0 if field == "pattern" else float(toks[-1])
            if layout == "coordinate":
                i, j = int(toks[0]), int(toks[1])
        except ValueError:
            raise InputError(f"{shown(' '.join(toks)[:16])} is not an entry (expected integers and a number)",
                             source=str(p), line=ln) from None
        if not np.isfinite(v):
            raise InputError("a value is not finite (NaN or inf)", source=str(p), line=ln)
        if layout == "coordinate":
            if not (1 <= i <= nr and 1 <= j <= nc):
                raise InputError(f"entry ({i}, {j}) is outside the declared {nr} x {nc}", source=str(p), line=ln)
            rows.append(i - 1)
            cols.append(j - 1)
        vals.append(v)
    if layout == "array":  # column-major; symmetric formats give the lower triangle
        if symmetry == "general":
            cols, rows = np.divmod(np.arange(nr * nc), nr)
        else:
            first = 0 if symmetry == "symmetric" else 1  # below the diagonal only for skew-symmetric
            pairs = np.array([(i, j) for j in range(nc) for i in range(j + first, nr)], dtype=np.int64).reshape(-1, 2)
            rows, cols = pairs[:, 0], pairs[:, 1]
    rows, cols, vals = np.asarray(rows, np.int64), np.asarray(cols, np.int64), np.asarray(vals, float)
    if symmetry != "general":
        off = rows != cols
        sign = 1.0 if symmetry == "symmetric" else -1.0
        rows, cols, vals = (np.concatenate([rows, cols[off]]), np.concatenate([cols, rows[off]]),
                            np.concatenate([vals, sign * vals[off]]))
    return sp.coo_matrix((vals, (rows, cols)), shape=(nr, nc))


def read_text_table(path) -> tuple[list[str] | None, np.ndarray]:
    """Numbers of a CSV / whitespace table: (header or None, array (rows, cols)).

    Separators: comma, semicolon, tab or blanks. ``#`` starts a comment. A first line that is not
    numeric is the header. Complex entries (``1+2j``) are accepted.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError("file does not exist", source=str(p))
    try:
        text = p.read_text(errors="strict")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", source=str(p)) from None
    header, rows, width, cplx = None, [], None, False
    for i, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        for sep in (",", ";", "\t"):
            line = line.replace(sep, " ")
        toks = line.split()
        vals, bad = [], None
        for k, t in enumerate(toks):
            try:
                if "j" in t.lower():
                    vals.append(complex(t.lower().replace("i", "j")))
                    cplx = True
                else:
                    vals.append(float(t))
            except ValueError:
                bad = k
                break
        if bad is not None:
            if header is None and not rows:
                header = toks
                continue
            # the offending token only (at most 16 characters): never a line of the file
            raise InputError(f"value {bad + 1} of the line, {toks[bad][:16]!r}, is not a number", source=str(p),
                             line=i)
        if width is None:
            width = len(vals)
        elif len(vals) != width:
            raise InputError(f"{len(vals)} values, expected {width} as on the first data line", source=str(p), line=i)
        for v in vals:
            if not np.isfinite(v):
                raise InputError("a value is not finite (NaN or inf)", source=str(p), line=i)
        rows.append(vals)
    if not rows:
        raise InputError("no data line", source=str(p))
    return header, np.array(rows, dtype=complex if cplx else float)


def read_array(path, name: str | None = None) -> np.ndarray:
    """A dense array from ``.npy``, ``.npz``, ``.mat`` (``"file:NAME"``) or a text/CSV table."""
    p, name, suf = _existing(path, name)
    try:
        if suf == ".npy":
            return np.load(str(p), allow_pickle=False)
        if suf == ".npz":
            with np.load(str(p), allow_pickle=False) as z:
                return np.asarray(_pick({k: z[k] for k in z.files}, name, p, "array"))
        if suf == ".mat":
            a = _pick(_loadmat(p), name, p, "array")
            return a.toarray() if sp.issparse(a) else np.asarray(a)
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"cannot read the array: {exc}", source=str(p)) from None
    return read_text_table(p)[1]


def read_dof_labels(path_or_array, n: int | None = None, source: str | None = None) -> np.ndarray:
    """DOF labels (n, 2) = (node, component 0..5) from an array or file.

    Components in the file are Nastran's 1..6 (or names T1..R3 in a text table's second column).
    """
    src = source
    if isinstance(path_or_array, (str, os.PathLike, tuple)):
        p, var = _spec(path_or_array)
        src = str(p)
        if p.suffix.lower() in (".csv", ".txt", ".dat", "") and p.is_file():
            rows = []
            try:
                text = p.read_text(errors="replace")
            except OSError as exc:
                raise InputError(f"cannot read: {exc.strerror or type(exc).__name__}", source=src) from None
            for i, raw in enumerate(text.splitlines(), 1):
                line = raw.split("#", 1)[0].replace(",", " ").replace(";", " ").split()
                if not line:
                    continue
                try:
                    node = int(line[0])
                    c = line[1].upper()
                    comp = COMPONENT_NAMES.index(c) + 1 if c in COMPONENT_NAMES else int(c)
                except (ValueError, IndexError):
                    if not rows:
                        continue  # header
                    raise InputError(f"expected 'node, component' (an integer and 1..6 or T1..R3), got "
                                     f"{' '.join(line[:2])[:16]!r}", source=src, line=i) from None
                rows.append((node, comp))
            arr = np.array(rows, dtype=np.int64).reshape(-1, 2)
        else:
            arr = np.asarray(read_array(path_or_array))
    else:
        arr = np.asarray(path_or_array)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.dtype.kind not in "iuf":
        raise InputError(f"DOF labels must be (node, component) pairs, got shape {arr.shape}", source=src)
    if arr.dtype.kind == "f" and np.any(arr != np.round(arr)):
        raise InputError("DOF labels must be integers", source=src)
    arr = arr.astype(np.int64)
    if np.any((arr[:, 1] < 1) | (arr[:, 1] > 6)):
        raise InputError("DOF label components must be 1..6 (T1..R3)", source=src)
    if n is not None and arr.shape[0] != n:
        raise InputError(f"{arr.shape[0]} DOF labels for {n} DOFs", source=src)
    return np.column_stack([arr[:, 0], arr[:, 1] - 1])


def load_matrix_model(k: Mapping[str, object], m=None, *, dof_labels=None, k0=None, m0=None,
                      parameters=None, name: str = "", c=None, d=None, c0=None, d0=None) -> "object":
    """A Model from matrix files: ``k = {substructure: path}``, ``m`` a path or such a mapping.

    Paths may name a variable: ``"pieces.mat:K3"``. ``dof_labels``: array or file (node,
    component 1..6). ``c`` and ``d``: viscous [N s/m] and structural [N/m] damping matrices,
    each a path (whole) or a mapping substructure -> path, as ``m``; ``c0``, ``d0`` fixed parts
    (:func:`recalage.model.from_matrices.model_from_matrices`).
    """
    def many(v):
        return None if v is None else ({s: read_matrix(x) for s, x in v.items()} if isinstance(v, Mapping)
                                       else read_matrix(v))

    kp = {s: read_matrix(v) for s, v in k.items()}
    mp = many(m)
    n = next(iter(kp.values())).shape[0]
    lab = None if dof_labels is None else read_dof_labels(dof_labels, n)
    one = lambda v: None if v is None else read_matrix(v)  # noqa: E731
    sources = {f"K {s}": v for s, v in k.items()}  # errors about a matrix name its file
    for fam, v in (("M", m), ("C", c), ("D", d)):
        if isinstance(v, Mapping):
            sources.update({f"{fam} {s}": x for s, x in v.items()})
        elif v is not None:
            sources[fam] = v
    sources.update({lbl: v for lbl, v in (("K0", k0), ("M0", m0), ("C0", c0), ("D0", d0)) if v is not None})
    return model_from_matrices(kp, mp, dof_labels=lab, k0=one(k0), m0=one(m0), parameters=parameters, name=name,
                               c_pieces=many(c), d_pieces=many(d), c0=one(c0), d0=one(d0),
                               sources={lbl: str(v[0] if isinstance(v, tuple) else v) for lbl, v in sources.items()})


def sensors_from_dofs(model, dofs, *, one_based: bool = True, labels=None, source: str | None = None) -> Sensors:
    """Sensors on model DOFs.

    Parameters
    ----------
    model : Model
    dofs : array_like of int, shape (m,), or shape (m, 2)
        Free-DOF indices (1-based by default, as MATLAB writes them), or (node, component 1..6) pairs.
    labels : sequence of str, optional

    Returns
    -------
    Sensors
        Directions are unit vectors along the DOF's component axis.
    """
    d = np.asarray(dofs)
    if d.dtype.kind not in "iuf" or d.size == 0:
        raise InputError(f"measured DOFs must be integers (1-based indices or node, component pairs), got "
                         f"{d.dtype} values of shape {d.shape}", source=source)
    if d.dtype.kind == "f" and not np.all(np.isfinite(d)):
        raise InputError("measured DOFs must be finite integers", source=source)
    free = model.dofmap.free_labels()
    if d.ndim == 1 or (d.ndim == 2 and d.shape[1] == 1):
        idx = d.reshape(-1)
        if idx.dtype.kind == "f" and np.any(idx != np.round(idx)):
            raise InputError("measured-DOF indices must be integers", source=source)
        idx = idx.astype(np.int64) - (1 if one_based else 0)
        bad = (idx < 0) | (idx >= model.n_dof)
        if np.any(bad):
            k = int(idx[np.argmax(bad)]) + (1 if one_based else 0)
            raise InputError(f"measured DOF {k} is outside 1..{model.n_dof}" if one_based else
                             f"measured DOF {k} is outside 0..{model.n_dof - 1}", source=source)
        nodes, comps = free[idx, 0], free[idx, 1]
    elif d.ndim == 2 and d.shape[1] == 2:
        if d.dtype.kind == "f" and np.any(d != np.round(d)):
            raise InputError("(node, component) pairs must be integers", source=source)
        nodes, comps = d[:, 0].astype(np.int64), d[:, 1].astype(np.int64) - 1
        model.dofmap.raw_index(nodes, np.clip(comps, 0, 5))  # raises for an unknown node or DOF
        if np.any((comps < 0) | (comps > 5)):
            raise InputError("sensor components must be 1..6", source=source)
    else:
        raise InputError(f"measured DOFs must be indices (m,) or (node, component) pairs (m, 2); got {d.shape}",
                         source=source)
    dirs = np.zeros((len(nodes), 3))
    dirs[np.arange(len(nodes)), comps % 3] = 1.0
    lab = [f"{int(n)}:{COMPONENT_NAMES[int(c)]}" for n, c in zip(nodes, comps)] if labels is None else list(labels)
    pairs = list(zip(nodes.tolist(), comps.tolist()))
    if len(set(pairs)) != len(pairs):
        dup = next(p for p in pairs if pairs.count(p) > 1)
        raise InputError(f"duplicate channel: DOF (node {dup[0]}, {COMPONENT_NAMES[dup[1]]}) is measured twice",
                         source=source)
    return Sensors(np.array(lab), nodes, dirs, comps >= 3)


def read_modal_arrays(frequencies, shapes, sensors: Sensors, *, weights=None, quantity: str = "displacement",
                      mode_labels=None) -> ModalData:
    """ModalData from frequencies [Hz] and shapes (m sensors x n modes), as arrays or files."""
    src_f = str(frequencies) if isinstance(frequencies, (str, os.PathLike)) else None
    src_s = str(shapes) if isinstance(shapes, (str, os.PathLike)) else None
    f = read_array(frequencies) if src_f else np.asarray(frequencies)
    s = read_array(shapes) if src_s else np.asarray(shapes)
    f = np.asarray(f).reshape(-1)
    if np.iscomplexobj(f):
        raise InputError("frequencies must be real [Hz]", source=src_f)
    if f.dtype.kind not in "fiu":
        raise InputError(f"frequencies must be numbers [Hz], got {f.dtype} values", source=src_f)
    s = np.asarray(s)
    if s.dtype.kind not in "fciu" or s.ndim not in (1, 2):
        raise InputError(f"shapes must be a (sensors, modes) array of numbers, got {s.dtype} of shape {s.shape}",
                         source=src_s)
    if s.ndim == 1:
        s = s.reshape(-1, 1)
    if s.shape[0] != sensors.n and s.shape[1] == sensors.n and s.shape[0] == f.size:
        s = s.T  # modes x sensors
    if s.shape != (sensors.n, f.size):
        raise InputError(f"shapes have shape {s.shape}; expected ({sensors.n} sensors, {f.size} modes)", source=src_s)
    try:
        return ModalData(f.astype(float), s, sensors, mode_labels=mode_labels, weights=weights, quantity=quantity)
    except InputError as exc:
        raise InputError(str(exc), source=src_s or src_f) from None
