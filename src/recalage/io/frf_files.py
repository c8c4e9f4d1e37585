"""Measured FRFs from ``.npz`` and ``.csv`` files (docs/study-file.md, "FRF files"), and back.

npz layout (arrays; ``m`` channels, ``n_exc`` excitations, ``n_freq`` lines):

- ``frequencies_hz`` (n_freq,): the lines [Hz], increasing;
- ``frf`` (m, n_exc, n_freq), complex: response per unit force, or ``frf_magnitude`` and
  ``frf_phase_deg`` of that shape;
- the channels as for modes: ``sensor_nodes`` (m,) + ``sensor_directions`` (m, 3) [+ ``sensor_labels``,
  ``sensor_rotational``], or ``dofs`` (1-based indices (m,) or (node, component 1..6) (m, 2));
- the excitations likewise: ``excitation_nodes`` + ``excitation_directions`` [+ ``excitation_labels``,
  ``excitation_rotational``], or ``excitation_dofs``;
- optional: ``std`` (m, n_exc, n_freq) or a number (standard deviation of each value, same units),
  ``quantity`` and ``estimator`` (0-d strings).

csv layout (long: one row per channel, excitation and line; ``#`` comments; a header naming the
columns, in any order): ``sensor``, ``excitation``, ``frequency_hz``, then ``real`` and ``imag`` or
``magnitude`` and ``phase_deg``, and optionally ``std``. The channel and excitation labels are
those of the sensor tables given with it; every (channel, excitation) pair must have the same
lines. Errors name the file, the line and the column.
"""

from __future__ import annotations

import csv
import difflib
import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..measurement.frf_data import FRFData
from ..measurement.modal_data import QUANTITIES, Sensors

NPZ_ARRAYS = ("frequencies_hz", "frf", "frf_magnitude", "frf_phase_deg", "sensor_nodes", "sensor_directions",
              "sensor_labels", "sensor_rotational", "dofs", "excitation_nodes", "excitation_directions",
              "excitation_labels", "excitation_rotational", "excitation_dofs", "std", "quantity", "estimator")
CSV_COLUMNS = ("sensor", "excitation", "frequency_hz", "real", "imag", "magnitude", "phase_deg", "std")


def _array(arrays: dict, key: str, src: str, ndim: tuple, kinds: str, what: str) -> np.ndarray:
    a = arrays[key]
    if a.ndim not in ndim or a.dtype.kind not in kinds:
        raise InputError(f"array '{key}' has shape {a.shape} and type {a.dtype}; expected {what}", source=src)
    if a.dtype.kind in "fc" and not np.all(np.isfinite(a)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
        raise InputError(f"array '{key}' has a non-finite value at index {bad}", source=src)
    return a


def _string(arrays: dict, key: str, src: str) -> str | None:
    if key not in arrays:
        return None
    a = arrays[key]
    if a.ndim != 0 or a.dtype.kind not in "US":
        raise InputError(f"array '{key}' must be one string (0-d), got shape {a.shape} of {a.dtype}", source=src)
    return str(a)


def _channels(arrays: dict, prefix: str, dofs_key: str, n_expected: int, model, src: str) -> Sensors:
    """Sensors (prefix "sensor") or excitations (prefix "excitation") of an npz file."""
    from .matrices import sensors_from_dofs

    nk = f"{prefix}_nodes"
    what = "channels" if prefix == "sensor" else "excitations"
    if nk in arrays:
        if dofs_key in arrays:
            raise InputError(f"give '{nk}' and '{prefix}_directions', or '{dofs_key}', not both", source=src)
        nodes = _array(arrays, nk, src, (1,), "iu", f"integer FE node ids, shape ({n_expected},)")
        m = nodes.shape[0]
        if f"{prefix}_directions" not in arrays:
            raise InputError(f"array '{prefix}_directions' ({m}, 3) is missing: '{nk}' needs it", source=src)
        d = _array(arrays, f"{prefix}_directions", src, (2,), "fiu", f"({m}, 3) direction cosines")
        lab = arrays.get(f"{prefix}_labels")
        default = [str(i + 1) for i in range(m)] if prefix == "sensor" else [f"F{i + 1}" for i in range(m)]
        lab = np.array(default) if lab is None else _array(arrays, f"{prefix}_labels", src, (1,), "UiuS",
                                                           f"({m},) labels")
        rot = arrays.get(f"{prefix}_rotational")
        if rot is not None:
            rot = _array(arrays, f"{prefix}_rotational", src, (1,), "biu", f"({m},) booleans")
        for key, a, want in ((f"{prefix}_directions", d, (m, 3)), (f"{prefix}_labels", lab, (m,)),
                             (f"{prefix}_rotational", rot, (m,))):
            if a is not None and a.shape != want:
                raise InputError(f"array '{key}' has shape {a.shape}; expected {want} for {m} '{nk}'", source=src)
        try:
            s = Sensors(lab.astype(str), nodes, d, rot)
        except InputError as exc:
            raise InputError(f"{what}: {exc}", source=src) from None
    elif dofs_key in arrays:
        dofs = _array(arrays, dofs_key, src, (1, 2), "iuf", "1-based DOF indices (m,) or (node, component) (m, 2)")
        s = sensors_from_dofs(model, dofs, source=src)
        if prefix == "excitation":
            s = Sensors(np.array([f"F{x}" for x in s.labels]), s.nodes, s.directions, s.rotational)
    else:
        raise InputError(f"give '{nk}' and '{prefix}_directions', or '{dofs_key}' (1-based), for the {what}",
                         source=src)
    if s.n != n_expected:
        raise InputError(f"{s.n} {what} but 'frf' has {n_expected} along that axis", source=src)
    return s


def read_frf_npz(path: str | os.PathLike, model, *, quantity: str | None = None) -> FRFData:
    """FRFs from an ``.npz`` file (layout in the module docstring); errors name the file and the array.

    Parameters
    ----------
    path : path-like
    model : Model
        For channels given as DOFs.
    quantity : {"displacement", "velocity", "acceleration"}, optional
        What the FRFs measure per newton, when the file does not say (an error when it says otherwise;
        default displacement).

    Returns
    -------
    FRFData
    """
    src = str(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 - not an npz, a pickled array, a truncated file
        raise InputError(f"cannot read: {exc}", source=src) from None
    extra = sorted(set(arrays) - set(NPZ_ARRAYS))
    if extra:
        near = difflib.get_close_matches(extra[0], NPZ_ARRAYS, n=1, cutoff=0.5)
        raise InputError(f"unknown array '{extra[0]}'" + (f"; did you mean '{near[0]}'?" if near else
                                                           f" (valid: {', '.join(NPZ_ARRAYS)})"), source=src)
    if "frequencies_hz" not in arrays:
        raise InputError(f"array 'frequencies_hz' is missing (it has {sorted(arrays)})", source=src)
    f = _array(arrays, "frequencies_hz", src, (1,), "fiu", "one frequency [Hz] per line, shape (n_freq,)")
    nf = f.shape[0]
    if "frf" in arrays:
        if "frf_magnitude" in arrays or "frf_phase_deg" in arrays:
            raise InputError("give 'frf', or 'frf_magnitude' and 'frf_phase_deg', not both", source=src)
        h = _array(arrays, "frf", src, (3,), "fciu", "(channels, excitations, lines) complex numbers")
    elif "frf_magnitude" in arrays and "frf_phase_deg" in arrays:
        mag = _array(arrays, "frf_magnitude", src, (3,), "fiu", "(channels, excitations, lines) real numbers")
        ph = _array(arrays, "frf_phase_deg", src, (3,), "fiu", "(channels, excitations, lines) degrees")
        if mag.shape != ph.shape:
            raise InputError(f"arrays 'frf_magnitude' {mag.shape} and 'frf_phase_deg' {ph.shape} differ in shape",
                             source=src)
        if np.any(mag < 0):
            raise InputError("array 'frf_magnitude' has a negative value", source=src)
        h = mag * np.exp(1j * np.deg2rad(ph))
    else:
        raise InputError("array 'frf' (complex) or 'frf_magnitude' and 'frf_phase_deg' is missing", source=src)
    if h.shape[2] != nf:
        raise InputError(f"array 'frf' has shape {h.shape}; its last axis must be the {nf} lines of "
                         "'frequencies_hz'", source=src)
    sens = _channels(arrays, "sensor", "dofs", h.shape[0], model, src)
    exc = _channels(arrays, "excitation", "excitation_dofs", h.shape[1], model, src)
    q = _string(arrays, "quantity", src)
    if q is not None and quantity is not None and q != quantity:
        raise InputError(f"the file's FRFs are {q} per force, not {quantity}", source=src)
    q = q or quantity or "displacement"
    if q not in QUANTITIES:
        raise InputError(f"quantity '{q}' is not one of {QUANTITIES}", source=src)
    est = _string(arrays, "estimator", src) or "unknown"
    std = None
    if "std" in arrays:
        s = _array(arrays, "std", src, (0, 3), "fiu", "a number or (channels, excitations, lines) deviations")
        std = np.broadcast_to(np.abs(s.astype(float)), h.shape).copy() if s.ndim == 0 else s
    try:
        return FRFData(f.astype(float), h, sens, exc, quantity=q, estimator=est, std=std)
    except InputError as exc_:
        raise InputError(str(exc_), source=src) from None


def _float(tok: str, col: str, src: str, line: int) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise InputError(f"column '{col}': '{tok}' is not a number", source=src, line=line) from None
    if not np.isfinite(v):
        raise InputError(f"column '{col}': {tok} is not finite", source=src, line=line)
    return v


def _csv_lines(path, src: str) -> list[tuple[int, str]]:
    """(line number, text) of the lines that are not empty once ``#`` comments are cut."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", source=src) from None
    rows = [(i, line.split("#", 1)[0]) for i, line in enumerate(text.splitlines(), 1)]
    rows = [(i, line) for i, line in rows if line.strip()]
    if not rows:
        raise InputError("the file has no line", source=src)
    return rows


def _csv_header(hline: int, header: str, src: str) -> tuple[str, list[str], bool]:
    """(delimiter, column names, polar: magnitude and phase rather than real and imaginary parts)."""
    dialect = ";" if header.count(";") > header.count(",") else ","
    cols = [c.strip().lower() for c in next(csv.reader([header], delimiter=dialect))]
    for c in cols:
        if c not in CSV_COLUMNS:
            near = difflib.get_close_matches(c, CSV_COLUMNS, n=1, cutoff=0.5)
            raise InputError(f"unknown column '{c}'" + (f"; did you mean '{near[0]}'?" if near else
                                                       f" (columns: {', '.join(CSV_COLUMNS)})"), source=src, line=hline)
    if len(set(cols)) != len(cols):
        raise InputError("a column is named twice", source=src, line=hline)
    need = ["sensor", "excitation", "frequency_hz"]
    polar = "magnitude" in cols or "phase_deg" in cols
    need += ["magnitude", "phase_deg"] if polar else ["real", "imag"]
    if polar and ("real" in cols or "imag" in cols):
        raise InputError("give 'real' and 'imag', or 'magnitude' and 'phase_deg', not both", source=src, line=hline)
    missing = [c for c in need if c not in cols]
    if missing:
        raise InputError(f"column '{missing[0]}' is missing (header: {', '.join(cols)})", source=src, line=hline)
    return dialect, cols, polar


def _label_index(label: str, index: dict, column: str, table: str, src: str, line: int) -> int:
    if label not in index:
        near = difflib.get_close_matches(label, list(index), n=1)
        raise InputError(f"column '{column}': '{label}' is not {table}" + (f"; did you mean '{near[0]}'?" if near
                                                                            else ""), source=src, line=line)
    return index[label]


def _csv_value(tok: list[str], at: dict, polar: bool, src: str, i: int) -> tuple[float, complex, float | None]:
    """(frequency [Hz], complex FRF value, std or None) of one row's fields."""
    f = _float(tok[at["frequency_hz"]], "frequency_hz", src, i)
    if polar:
        mag, ph = _float(tok[at["magnitude"]], "magnitude", src, i), _float(tok[at["phase_deg"]], "phase_deg", src, i)
        if mag < 0:
            raise InputError(f"column 'magnitude': {mag:g} is negative", source=src, line=i)
        h = mag * np.exp(1j * np.deg2rad(ph))
    else:
        h = complex(_float(tok[at["real"]], "real", src, i), _float(tok[at["imag"]], "imag", src, i))
    sd = _float(tok[at["std"]], "std", src, i) if "std" in at else None
    if sd is not None and sd < 0:
        raise InputError(f"column 'std': {sd:g} is negative", source=src, line=i)
    return f, h, sd


def _csv_values(rows, dialect: str, cols: list[str], polar: bool, sensors: Sensors, excitations: Sensors,
                src: str) -> dict:
    """(sensor row, excitation row) -> {frequency: (value, std)} of the data rows; no value twice."""
    at = {c: k for k, c in enumerate(cols)}
    si = {str(lab): k for k, lab in enumerate(sensors.labels)}
    ei = {str(lab): k for k, lab in enumerate(excitations.labels)}
    values: dict[tuple[int, int], dict[float, tuple[complex, float | None]]] = {}
    for i, line in rows:
        tok = [t.strip() for t in next(csv.reader([line], delimiter=dialect))]
        if len(tok) != len(cols):
            raise InputError(f"{len(tok)} fields, the header has {len(cols)}", source=src, line=i)
        s, e = tok[at["sensor"]], tok[at["excitation"]]
        k = _label_index(s, si, "sensor", "a channel of the sensor table", src, i)
        x = _label_index(e, ei, "excitation", "an excitation of the excitation table", src, i)
        f, h, sd = _csv_value(tok, at, polar, src, i)
        pair = values.setdefault((k, x), {})
        if f in pair:
            raise InputError(f"a second value for sensor '{s}', excitation '{e}' at {f:g} Hz", source=src, line=i)
        pair[f] = (h, sd)
    if not values:
        raise InputError("the file has a header but no FRF value", source=src)
    return values


def _common_lines(values: dict, sensors: Sensors, excitations: Sensors, src: str):
    """(frequency lines, sensor rows, excitation rows): every pair has the same lines, none is missing."""
    lines = None
    for (k, e), pair in sorted(values.items()):
        fs = np.array(sorted(pair))
        if lines is None:
            lines = fs
        elif fs.shape != lines.shape or not np.array_equal(fs, lines):
            raise InputError(f"sensor '{sensors.labels[k]}', excitation '{excitations.labels[e]}' has other frequency "
                             f"lines than the first pair ({fs.size} vs {lines.size})", source=src)
    used_s = sorted({k for k, _ in values})
    used_e = sorted({e for _, e in values})
    for k in used_s:
        for e in used_e:
            if (k, e) not in values:
                raise InputError(f"no FRF for sensor '{sensors.labels[k]}' and excitation '{excitations.labels[e]}'",
                                 source=src)
    return lines, used_s, used_e


def read_frf_csv(path: str | os.PathLike, sensors: Sensors, excitations: Sensors, *,
                 quantity: str = "displacement", estimator: str = "unknown") -> FRFData:
    """FRFs from a long-format ``.csv`` file (layout in the module docstring).

    Parameters
    ----------
    path : path-like
    sensors, excitations : Sensors
        The channels and the force points the file's ``sensor`` and ``excitation`` columns name.
    quantity : {"displacement", "velocity", "acceleration"}
    estimator : str

    Returns
    -------
    FRFData
    """
    src = str(path)
    rows = _csv_lines(path, src)
    dialect, cols, polar = _csv_header(*rows[0], src)
    values = _csv_values(rows[1:], dialect, cols, polar, sensors, excitations, src)
    lines, used_s, used_e = _common_lines(values, sensors, excitations, src)
    H = np.empty((len(used_s), len(used_e), lines.size), complex)
    std = np.empty(H.shape) if "std" in cols else None
    for a, k in enumerate(used_s):
        for b, e in enumerate(used_e):
            for c, f in enumerate(lines):
                H[a, b, c], sd = values[(k, e)][f]
                if std is not None:
                    std[a, b, c] = sd
    try:
        return FRFData(lines, H, sensors.subset(np.array(used_s)), excitations.subset(np.array(used_e)),
                       quantity=quantity, estimator=estimator, std=std)
    except InputError as exc:
        raise InputError(str(exc), source=src) from None


def write_frf_npz(path: str | os.PathLike, data: FRFData) -> Path:
    """Write FRF data as an ``.npz`` file of the layout :func:`read_frf_npz` reads (atomically)."""
    from .atomic import atomic_path

    s, e = data.sensors, data.excitations
    arrays = dict(frequencies_hz=data.frequencies_hz, frf=data.frf, sensor_nodes=s.nodes, sensor_directions=s.directions,
                  sensor_labels=s.labels, sensor_rotational=s.rotational, excitation_nodes=e.nodes,
                  excitation_directions=e.directions, excitation_labels=e.labels, excitation_rotational=e.rotational,
                  quantity=np.array(data.quantity), estimator=np.array(data.estimator))
    if data.std is not None:
        arrays["std"] = data.std
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
    return Path(path)


def write_frf_csv(path: str | os.PathLike, data: FRFData) -> Path:
    """Write FRF data as a long-format ``.csv`` file (real and imaginary parts, 17 digits; atomically)."""
    from .atomic import write_text

    head = "sensor,excitation,frequency_hz,real,imag" + (",std" if data.std is not None else "")
    out = [f"# recalage FRFs: {data.quantity} per force, estimator {data.estimator}", head]
    for k, s in enumerate(data.sensors.labels):
        for e, x in enumerate(data.excitations.labels):
            for c, f in enumerate(data.frequencies_hz):
                h = complex(data.frf[k, e, c])
                row = f"{s},{x},{float(f)!r},{h.real!r},{h.imag!r}"
                out.append(row + (f",{float(data.std[k, e, c])!r}" if data.std is not None else ""))
    write_text(path, "\n".join(out) + "\n")
    return Path(path)
