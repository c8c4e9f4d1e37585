"""The FRF parts of a study file: FRF test sources, the ``[frequencies]`` selection, ``[damping]``.

Used by the study loader (docs/study-file.md, "FRF studies"). Every function takes ``err``, the
loader's error factory (an InputError naming the study file), and the already type-checked tables.
"""

from __future__ import annotations

import dataclasses
import difflib
from typing import Callable

import numpy as np

from ..errors import InputError
from ..measurement.frf_data import FRFData, resonance_lines

#: keys of the [frequencies] table (types checked by the study loader)
FREQUENCY_SCHEMA = {"select": (str, list), "band": list, "max_peaks": int, "per_peak": int,
                    "prominence": (float, int), "tolerance_hz": (float, int), "weights": list}
#: keys of the [damping] table
DAMPING_SCHEMA = {"loss_factor": (float, int, dict), "loss_factor_bounds": list, "rayleigh": list,
                  "rayleigh_substructure": str, "damper_bounds": list}


def _pair(err, v, key: str, *, positive: bool = False) -> tuple[float, float]:
    ok = isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                     and np.isfinite(x) for x in v)
    if not ok or not v[0] < v[1] or (positive and v[0] < 0):
        raise err(f"{key} = {v!r} must be two finite numbers [low, high] with low < high"
                  + (" and low >= 0" if positive else ""))
    return float(v[0]), float(v[1])


def _positive_int(err, v, key: str) -> int:
    if not isinstance(v, int) or isinstance(v, bool) or v < 1:
        raise err(f"{key} = {v!r} must be a positive integer")
    return v


def select_lines(err: Callable[[str], InputError], data: FRFData, table: dict) -> FRFData:
    """The FRF lines a study uses: ``[frequencies]`` ``band``, then ``select`` ("auto", "all" or a list).

    ``select = "auto"`` (the default) keeps the resonances and their half-power points
    (:func:`recalage.measurement.frf_data.resonance_lines`, with ``max_peaks``, ``per_peak`` and
    ``prominence``); a list of frequencies [Hz] keeps the nearest measured line to each, which must
    lie within ``tolerance_hz`` (default half the smallest line spacing). ``weights`` (one per
    line kept) sets z(omega).
    """
    if "band" in table:
        lo, hi = _pair(err, table["band"], "frequencies.band", positive=True)
        try:
            data = data.select_band(lo, hi)
        except InputError as exc:
            raise err(f"frequencies.band = {table['band']!r}: {exc} (the test has lines "
                      f"{data.frequencies_hz[0]:g}-{data.frequencies_hz[-1]:g} Hz)") from None
    sel = table.get("select", "auto")
    auto_keys = [k for k in ("max_peaks", "per_peak", "prominence") if k in table]
    if sel != "auto" and auto_keys:
        raise err(f"key 'frequencies.{auto_keys[0]}' applies to select = \"auto\" only (select = {sel!r})")
    if "tolerance_hz" in table and not isinstance(sel, list):
        raise err("key 'frequencies.tolerance_hz' applies to a list of frequencies only (select = [...])")
    if isinstance(sel, str):
        if sel not in ("auto", "all"):
            near = difflib.get_close_matches(sel, ["auto", "all"], n=1, cutoff=0.3)
            raise err(f"frequencies.select = {sel!r} is not \"auto\", \"all\" or a list of frequencies [Hz]"
                      + (f"; did you mean '{near[0]}'?" if near else ""))
        if sel == "auto":
            kw = {}
            if "max_peaks" in table:
                kw["max_peaks"] = _positive_int(err, table["max_peaks"], "frequencies.max_peaks")
            if "per_peak" in table:
                kw["per_peak"] = _positive_int(err, table["per_peak"], "frequencies.per_peak")
            if "prominence" in table:
                p = float(table["prominence"])
                if not 0 <= p < 1:
                    raise err(f"frequencies.prominence = {p:g} must be in [0, 1)")
                kw["prominence"] = p
            data = data.select_frequencies(resonance_lines(data, **kw))
    else:
        if not sel or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x) and x > 0
                               for x in sel):
            raise err(f"frequencies.select must be \"auto\", \"all\" or a non-empty array of positive frequencies "
                      f"[Hz], got {str(sel)[:60]}")
        f = data.frequencies_hz
        spacing = np.diff(f).min() if f.size > 1 else np.inf
        tol = float(table.get("tolerance_hz", spacing / 2 if np.isfinite(spacing) else 1e-9 * f[0]))
        if not tol > 0:
            raise err(f"frequencies.tolerance_hz = {tol:g} must be positive")
        idx = []
        for x in sel:
            k = int(np.argmin(np.abs(f - x)))
            if abs(f[k] - x) > tol:
                raise err(f"frequencies.select: {x:g} Hz is not a measured line (nearest {f[k]:g} Hz, tolerance "
                          f"{tol:g} Hz)")
            if k in idx:
                raise err(f"frequencies.select: {x:g} Hz and another entry are the same line ({f[k]:g} Hz)")
            idx.append(k)
        data = data.select_frequencies(np.array(idx))
    if "weights" in table:
        w = table["weights"]
        if len(w) != data.n_freq or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                            and np.isfinite(x) and x >= 0 for x in w) or not sum(w) > 0:
            raise err(f"frequencies.weights must be {data.n_freq} non-negative numbers (one per line kept), "
                      "not all zero")
        data = dataclasses.replace(data, weights=np.asarray(w, float))
    return data


def apply_damping(err: Callable[[str], InputError], model, table: dict):
    """The model with the ``[damping]`` table's structural and Rayleigh damping, dampers re-bounded.

    ``loss_factor``: one loss factor for every substructure, or a table substructure -> eta (the
    others 0), as parameters ``eta_<substructure>`` bounded by ``loss_factor_bounds`` (default
    [0, 0.5]); ``rayleigh = [alpha, beta]`` (parameters ``alpha`` [1/s] and ``beta`` [s]);
    ``damper_bounds`` re-bounds the factors ``c_<substructure>`` of the deck's or files' dampers.
    """
    from ..model.damping import with_loss_factors, with_rayleigh

    if "loss_factor" in table and model.d_pieces:
        raise err("damping.loss_factor: the model has structural damping already (the deck's PARAM G / GE as "
                  "parameters eta_<substructure>, or model.d); drop damping.loss_factor (loss_factor_bounds re-bounds "
                  "them) or set model.dampers = \"none\"")
    if "loss_factor" in table:
        eta = table["loss_factor"]
        lo, hi = _pair(err, table["loss_factor_bounds"], "damping.loss_factor_bounds", positive=True) \
            if "loss_factor_bounds" in table else (0.0, 0.5)
        if isinstance(eta, dict):
            for s, v in eta.items():
                if not isinstance(v, (int, float)) or isinstance(v, bool) or not np.isfinite(v):
                    raise err(f"damping.loss_factor.{s} = {v!r} must be a number")
                if s not in model.substructures:
                    near = difflib.get_close_matches(str(s), list(model.substructures), n=3)
                    raise err(f"damping.loss_factor: unknown substructure '{s}'" + (f"; did you mean {near}?" if near
                                                                                   else ""))
        elif not np.isfinite(eta):
            raise err(f"damping.loss_factor = {eta!r} is not finite")
        try:
            model = with_loss_factors(model, eta, lower=lo, upper=hi)
        except InputError as exc:
            raise err(f"damping.loss_factor: {exc}") from None
    elif "loss_factor_bounds" in table:
        names = [p.name for p in model.parameters if p.name.startswith("eta_")
                 and any(t.matrix == "D" and model.parameter_names.index(p.name) in t.parameters for t in model.terms)]
        if not names:
            raise err("damping.loss_factor_bounds needs damping.loss_factor (or loss factors eta_<substructure> "
                      "from the deck's PARAM G / GE)")
        lo, hi = _pair(err, table["loss_factor_bounds"], "damping.loss_factor_bounds", positive=True)
        out = [n for n in names if not lo <= model.parameters[model.parameter_names.index(n)].value <= hi]
        if out:
            raise err(f"damping.loss_factor_bounds [{lo:g}, {hi:g}] exclude the deck's value of {out[0]}")
        model = dataclasses.replace(model, parameters=tuple(dataclasses.replace(p, lower=lo, upper=hi)
                                                            if p.name in names else p for p in model.parameters))
    if "rayleigh" in table:
        r = table["rayleigh"]
        if not (isinstance(r, list) and len(r) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                           and np.isfinite(x) and x >= 0 for x in r)):
            raise err(f"damping.rayleigh = {r!r} must be [alpha, beta]: two non-negative numbers (1/s, s)")
        try:
            model = with_rayleigh(model, float(r[0]), float(r[1]), substructure=table.get("rayleigh_substructure"))
        except InputError as exc:
            raise err(f"damping.rayleigh: {exc}") from None
    elif "rayleigh_substructure" in table:
        raise err("damping.rayleigh_substructure needs damping.rayleigh")
    if "damper_bounds" in table:
        lo, hi = _pair(err, table["damper_bounds"], "damping.damper_bounds", positive=True)
        if not lo > 0:
            raise err("damping.damper_bounds: the lower bound of a damper factor must be positive")
        names = [p.name for p in model.parameters if p.name.startswith("c_")
                 and any(t.matrix == "C" and model.parameter_names.index(p.name) in t.parameters for t in model.terms)]
        if not names:
            raise err("damping.damper_bounds: the model has no damper factor c_<substructure>")
        params = tuple(dataclasses.replace(p, lower=lo, upper=hi, value=min(max(p.value, lo), hi))
                       if p.name in names else p for p in model.parameters)
        model = dataclasses.replace(model, parameters=params)
    return model
