"""The sections of report.html, each ``fn(ctx: ReportContext) -> Section | None``.

Order of :data:`SECTIONS`: the study, warnings, test-analysis correlation, sensors, localisation,
convergence, parameters, pictures of the structure, provenance. A section returns None when the
run has nothing for it (``recalage evaluate`` has no iterations, for instance).
"""

from __future__ import annotations

import numpy as np

from . import figures as F
from .html import FigureBlock, ReportContext, Section, definition_list, esc, paragraph, table
from .structure import Geometry, error_map_figure, mode_shapes_figure, plane_of, sensor_map_figure

#: a paired mode below this MAC is reported as poorly correlated
LOW_MAC = 0.8
#: a parameter within this relative distance of a bound is "at its bound"
AT_BOUND = 1e-6


def _f(v, fmt: str) -> str:
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, fmt)


def _result(ctx: ReportContext):
    """The evaluation the pictures describe: the final model's, else the only one."""
    return ctx.final if ctx.final is not None else ctx.initial


def _xi(ctx: ReportContext):
    r = _result(ctx)
    return None if r is None else r.xi_T


def _geometry(ctx: ReportContext):
    if ctx.model is None:
        return None
    g = ctx.extra.get("_geometry")
    if g is None:
        g = Geometry.of(ctx.model)
        ctx.extra["_geometry"] = g
    return g


def _final_data(ctx: ReportContext):
    """The test data the final evaluation used (defective channels corrected or removed)."""
    up = ctx.update
    if up is not None and getattr(up, "problem", None) is not None:
        return up.problem.data
    if ctx.sensors is not None:
        return ctx.sensors.data
    return ctx.data


def _z_threshold(ctx: ReportContext) -> float:
    return float(ctx.extra.get("z_threshold", 6.0))


def _flagged(ctx: ReportContext) -> dict:
    """Channel -> "diagnosis, action" for every channel the sensor check acted on."""
    out = {}
    acts = ctx.summary.get("sensor_actions") or ([a.to_dict() for a in ctx.sensors.actions] if ctx.sensors else [])
    for a in acts:
        fac = "" if a.get("factor") is None else f" ×{a['factor']:.3g}"
        for s in a["sensors"]:
            other = [x for x in a["sensors"] if x != s]
            what = f"swap with {other[0]}" if a["diagnosis"] == "swap" and other else a["diagnosis"]
            out[str(s)] = f"{what} → {a['action']}{fac}"
    return out


# ----------------------------------------------------------------------------------- the study
def study_section(ctx: ReportContext) -> Section:
    s = ctx.summary
    items = [("command", f"recalage {ctx.command}")]
    m = ctx.model
    if m is not None:
        n_el = m.elements.n if m.elements is not None else 0
        items += [("model", f"{m.n_dof:,} degrees of freedom, {len(m.dofmap.node_ids):,} nodes, {n_el:,} elements, "
                            f"{len(m.substructures)} substructures, {len(m.parameters)} parameters")]
    d = ctx.data
    if d is not None and hasattr(d, "n_excitations"):
        items += [("test", f"FRFs: {d.n_freq} lines, {d.frequencies_hz.min():.4g} to {d.frequencies_hz.max():.4g} Hz, "
                           f"{d.n_excitations} excitations, {d.sensors.n} channels, {d.quantity} per force")]
    elif d is not None:
        n_rot = int(np.sum(d.sensors.rotational))
        items += [("test", f"{d.n_modes} modes, {d.frequencies_hz.min():.4g} to {d.frequencies_hz.max():.4g} Hz, "
                           f"{d.sensors.n} channels ({d.sensors.n - n_rot} translations, {n_rot} rotations), "
                           f"{d.quantity} shapes")]
    if "xi_T_all_channels" in s:
        items.append(("global CRE ξ_T", f"{s['xi_T_all_channels']:.3f} % initial with all channels, "
                                        f"{s['xi_T_initial']:.3f} % after the sensor check, "
                                        f"{s['xi_T_final']:.3f} % final ({s['stop_reason']})"))
    elif _xi(ctx) is not None:
        items.append(("global CRE ξ_T", f"{_xi(ctx):.3f} %"))
    blocks = [definition_list(items)]
    st = ctx.settings or s.get("settings") or {}
    if st:
        rows = [[k, ", ".join(map(str, v)) if isinstance(v, (list, tuple)) else ("-" if v is None else v)]
                for k, v in st.items()]
        blocks.append(table(["setting", "value"], rows, caption="Settings"))
    if m is not None and len(m.substructures) <= 60:
        par = {}
        for p in m.parameters:
            par.setdefault(p.substructure or "-", []).append(p.name)
        blocks.append(table(["substructure", "parameters"], [[k, ", ".join(v)] for k, v in par.items()],
                            caption="Parameters by substructure"))
    return Section("study", "Study", blocks)


# ----------------------------------------------------------------------------------- warnings
def derived_warnings(ctx: ReportContext) -> list[str]:
    """The limits this run met, in words (beyond the logged warnings)."""
    out = []
    s = ctx.summary
    reason = s.get("stop_reason")
    if reason and reason != "converged":
        x0 = s.get('settings', {}).get('xi_0', float('nan'))
        target = "the noise floor's band" if x0 == "auto" else f"the target ξ_0 = {x0} %"
        out.append(f"The updating stopped with '{reason}': ξ_T = {s.get('xi_T_final', float('nan')):.3f} % "
                   f"did not reach {target}.")
    nf = _noise(ctx)[0]
    if isinstance(nf, (int, float)) and "xi_T_final" in s and s["xi_T_final"] > 1.5 * nf:
        out.append(f"The final ξ_T = {s['xi_T_final']:.3f} % is above 1.5 times the noise floor ({nf:.3f} %): "
                   "a modelling error remains that the corrected parameters do not explain.")
    for w in list(s.get("limits") or []) + list(s.get("uncertainty_warnings") or []):
        out.append(str(w))
    for p in _at_bound(ctx):
        out.append(p.get("meaning") or
                   f"Parameter {p['name']} ended at its {p['bound']} bound ({p['value']:.6g}): the data ask for a "
                   "value outside the allowed range; widen the bound or question the model there.")
    r = _result(ctx)
    if r is not None:
        for row in r.mode_table_rows():
            if row["mac"] is None:
                out.append(f"Test mode {row['mode']} ({row['f_test']:.4g} Hz) has no model partner.")
            elif row["mac"] < LOW_MAC:
                out.append(f"Test mode {row['mode']} ({row['f_test']:.4g} Hz) pairs with MAC {row['mac']:.2f} only "
                           f"(< {LOW_MAC}).")
    for a in s.get("sensor_actions", []):
        if a["action"] == "removed":
            out.append(f"Channel {'/'.join(a['sensors'])} was removed: its misfit is not explained by a gain, "
                       "sign or cabling error.")
    unc = s.get("uncertainty")
    if isinstance(unc, dict):
        for w in unc.get("warnings", []) if isinstance(unc.get("warnings"), list) else []:
            out.append(str(w))
    for w in s.get("uncertainty_warnings") or []:
        out.append(str(w))
    for c in (s.get("reduction") or {}).get("checks", []):
        if not c.get("passed", True):
            out.append(f"Reduced against full-order ξ_T at {c.get('at')}: relative error "
                       f"{100 * c.get('relative_error', float('nan')):.3g} % above the tolerance.")
    return out


def warnings_section(ctx: ReportContext) -> Section:
    ws = list(dict.fromkeys(list(ctx.warnings) + derived_warnings(ctx)))
    if not ws:
        return Section("warnings", "Warnings", ['<div class="ok">No warning: every test mode pairs with MAC ≥ '
                                                 f'{LOW_MAC}, no parameter at a bound.</div>'])
    return Section("warnings", "Warnings", [f'<div class="warning">{esc(w)}</div>' for w in ws])


# ----------------------------------------------------------------------------------- correlation
def _mode_rows(result):
    return [[r["mode"], _f(r["f_test"], ".4f"), _f(r["f_model"], ".4f"), _f(r["delta_f"], "+.2f"),
             _f(r["mac"], ".3f"), _f(r["xi"], ".2f")] for r in result.mode_table_rows()]


def correlation_section(ctx: ReportContext) -> Section | None:
    r = _result(ctx)
    if r is None:
        return None
    hdr = ["mode", "f test [Hz]", "f model [Hz]", "Δf [%]", "MAC", "ξ [%]"]
    num = ["", "num", "num", "num", "num", "num"]
    blocks = []
    for res, what in ((ctx.initial, "initial model, all channels"), (ctx.final, "final model")):
        if res is None:
            continue
        rows = _mode_rows(res)
        rc = ["bad" if (x["mac"] is None or x["mac"] < LOW_MAC) else "" for x in res.mode_table_rows()]
        blocks.append(table(hdr, rows + [["ξ_T", "", "", "", "", f"{res.xi_T:.2f}"]],
                            caption=f"Correlation, {what}", classes=num, row_classes=rc + [""]))
    c = r.correlation
    if c is not None:
        ml = [str(i + 1) for i in range(c.mac.shape[1])]
        blocks.append(FigureBlock("mac.png", lambda: F.mac_figure(
            c.mac, c.test_labels, ml, title=F.title_of(ctx.name, "MAC, test against model modes", r.xi_T),
            xlabel="model mode", ylabel="test mode"),
            "MAC of every test mode with every model mode at the sensors (the diagonal of a well-correlated "
            "model is dark, the rest light)."))
        blocks.append(FigureBlock("test_automac.png", lambda: F.mac_figure(
            c.test_automac, c.test_labels, c.test_labels, title=F.title_of(ctx.name, "auto-MAC of the test"),
            xlabel="test mode", ylabel="test mode"),
            "Auto-MAC of the measured shapes: large off-diagonal values mean the sensors cannot tell those "
            "modes apart."))
    return Section("correlation", "Test-analysis correlation", blocks)


# ----------------------------------------------------------------------------------- sensors
def _case_weights_labels(data, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Weights z_j and labels of the n columns of a per-mode array: the modes of modal data, the
    (frequency line, excitation) cases of FRF data (as :class:`recalage.cre.forced.ForcedCREResult`)."""
    if data is not None and hasattr(data, "n_excitations") and data.n_freq * data.n_excitations == n:
        ne = data.n_excitations
        labels = np.array([f"{data.frequencies_hz[k]:g} Hz/{data.excitations.labels[e]}"
                           for k in range(data.n_freq) for e in range(ne)])
        return np.repeat(data.weights, ne) / ne, labels
    if data is not None and getattr(data, "weights", None) is not None and len(data.weights) == n:
        return data.weights, getattr(data, "mode_labels", np.arange(1, n + 1))
    return np.full(n, 1 / n), np.arange(1, n + 1)


def sensors_section(ctx: ReportContext) -> Section | None:
    r = ctx.initial
    labels = indicator = per_mode = weights = mode_labels = None
    if r is not None:
        labels, indicator, per_mode, weights, mode_labels = (r.sensor_labels, r.sensor_T, r.sensor, r.weights,
                                                             r.mode_labels)
    elif ctx.sensors is not None:
        sc = ctx.sensors.initial
        labels, indicator, per_mode = sc.labels, sc.indicator, sc.per_mode
        weights, mode_labels = _case_weights_labels(ctx.data, per_mode.shape[1])
    if labels is None:
        return None
    flagged = _flagged(ctx)
    xi = ctx.summary.get("xi_T_all_channels", r.xi_T if r is not None else None)
    blocks = []
    acts = ctx.summary.get("sensor_actions") or ([a.to_dict() for a in ctx.sensors.actions] if ctx.sensors else [])
    if acts:
        rows = [["/".join(a["sensors"]), a["diagnosis"], a["action"], _f(a.get("factor"), ".4g"),
                 _f(a.get("z_before"), ".1f"), _f(a.get("z_after"), ".1f")] for a in acts]
        blocks.append(table(["channel", "diagnosis", "action", "factor on the readings", "robust z before",
                             "robust z after"], rows, caption="Defective channels",
                            classes=["", "", "", "num", "num", "num"]))
    elif ctx.summary.get("sensor_actions") is not None or ctx.sensors is not None:
        blocks.append('<div class="ok">No defective channel found.</div>')
    zt = _z_threshold(ctx)
    blocks.append(FigureBlock("sensors.png", lambda: F.sensor_figure(
        labels, indicator, flagged=flagged, z_threshold=zt,
        title=F.title_of(ctx.name, "sensor indicator, all channels", xi)),
        f"Misfit of each channel over the modes (eq. 20) on a log scale; the dashed line is the detection "
        f"threshold (robust z-score {zt:g} on the square root); flagged channels are red, with their diagnosis "
        f"and the action taken."))
    g = _geometry(ctx)
    if g is not None and ctx.data is not None:
        s = ctx.data.sensors
        idx = {l: i for i, l in enumerate(map(str, labels))}
        take = [idx[l] for l in map(str, s.labels) if l in idx]
        if len(take) == s.n:
            blocks.append(FigureBlock("sensors_map.png", lambda: sensor_map_figure(
                g, s.nodes, np.asarray(indicator)[take], flagged=flagged, labels=s.labels,
                title=F.title_of(ctx.name, "channel misfit on the structure", xi)),
                "Every channel as a point at its node, coloured by its misfit (log scale); flagged channels "
                "circled in red and named."))
    frf = hasattr(ctx.data, "n_excitations")
    blocks.append(FigureBlock("sensors_per_mode.png", lambda: F.sensor_per_mode_figure(
        labels, per_mode, weights, mode_labels, case="" if frf else "mode",
        title=F.title_of(ctx.name, "sensor indicator per frequency line and excitation" if frf
                         else "sensor indicator per mode", xi)),
        "Which frequency lines (and excitations) make each channel's misfit (weighted by the line weights)."
        if frf else "Which modes make each channel's misfit (weighted by the mode weights z_j)."))
    order = np.argsort(-np.asarray(indicator))[:15]
    tot = float(np.sum(indicator)) or 1.0
    blocks.append(table(["channel", "misfit [-]", "share [%]", "flagged"],
                        [[str(labels[i]), f"{indicator[i]:.3e}", f"{100 * indicator[i] / tot:.1f}",
                          flagged.get(str(labels[i]), "")] for i in order],
                        caption="The 15 channels with the largest misfit", classes=["", "num", "num", ""]))
    return Section("sensors", "Sensors", blocks)


# ----------------------------------------------------------------------------------- localisation
def _loc_panel(loc, caption):
    return {"labels": loc.labels, "contributions": loc.contributions, "selected": loc.selected,
            "delta": loc.delta, "caption": caption, "candidates": getattr(loc, "candidates", None)}


def localisation_section(ctx: ReportContext) -> Section | None:
    locs = ctx.extra.get("localisations", ())
    up = ctx.update
    if not locs and up is None and _result(ctx) is not None:
        r = _result(ctx)
        from ..updating.localise import localise

        delta = float((ctx.settings or {}).get("delta", 0.8))
        locs = (("this model", localise(r, delta=delta)),)
    blocks = []
    names = {"all channels": "localization_initial.png", "after sensor handling": "localization.png",
             "this model": "localization.png"}
    for cap, loc in locs:
        fn = names.get(cap, "localization_" + "".join(ch if ch.isalnum() else "_" for ch in cap) + ".png")
        blocks.append(FigureBlock(fn, lambda loc=loc, cap=cap: F.localisation_figure(
            loc.labels, loc.contributions, loc.selected, loc.delta, candidates=getattr(loc, "candidates", None),
            title=F.title_of(ctx.name, f"localisation, {cap}", ctx.summary.get("xi_T_all_channels")
                             if cap == "all channels" else ctx.summary.get("xi_T_initial"))),
            f"Share of the CRE of each substructure ({cap}); red: selected (share ≥ δ × the largest); "
            f"dashed: the threshold."))
    if up is not None:
        panels = []
        prev = up.iterations[0].xi_T
        for it in up.iterations[1:]:
            if it.localisation is not None:
                panels.append(_loc_panel(it.localisation, f"iteration {it.number}: localisation on the model of "
                                         f"iteration {it.number - 1} (ξ_T = {prev:.3g} %) → corrected "
                                         f"{', '.join(it.corrected)}"))
            prev = it.xi_T
        if panels:
            blocks.append(FigureBlock("localization_iterations.png", lambda: F.iterations_figure(
                panels, title=F.title_of(ctx.name, "localisation per iteration", up.final.xi_T)),
                "The localisation that led to each correction."))
        unc = ctx.summary.get("uncorrectable")
        if isinstance(unc, dict) and unc:
            blocks.append(paragraph("Share of the CRE in parts with no free parameter (never selected): " + ", ".join(
                f"{k} {100 * v:.1f} %" for k, v in unc.items()), "note"))
    its = ctx.summary.get("iterations") or []
    if its:
        rows = [[str(d.get("iteration", "")),
                 ", ".join(d.get("selected") or []) or ("(significance step)" if d.get("iteration") else "-"),
                 ", ".join(d.get("corrected") or []) or "-", _f(d.get("xi_T"), ".3f")] for d in its]
        hdr = ["iteration", "selected substructures", "parameters corrected", "ξ_T [%]"]
        if any(d.get("reason") for d in its):
            hdr.append("why")
            for r, d in zip(rows, its):
                r.append(d.get("reason") or "")
        blocks.append(table(hdr, rows, caption="Iterations", classes=["num", "", "", "num", ""]))
    return Section("localisation", "Localisation", blocks) if blocks else None


# ----------------------------------------------------------------------------------- convergence
def _noise(ctx: ReportContext):
    """(value [%], (low, high) or None, verdict or "") of result.json's ``noise_floor``."""
    nf = ctx.summary.get("noise_floor")
    band, verdict = None, ""
    if isinstance(nf, dict):
        lo, hi = nf.get("low"), nf.get("high")
        for k in ("interval", "interval_90", "interval_95", "range"):
            if isinstance(nf.get(k), (list, tuple)) and len(nf[k]) == 2:
                lo, hi = nf[k]
        if isinstance(lo, (int, float)) and isinstance(hi, (int, float)):
            band = (float(lo), float(hi))
        verdict = str(nf.get("verdict") or "")
        nf = nf.get("value", nf.get("xi_T"))
    return (float(nf) if isinstance(nf, (int, float)) else None), band, verdict


def convergence_section(ctx: ReportContext) -> Section | None:
    its = ctx.summary.get("iterations")
    if not its:
        return None
    nf, band, verdict = _noise(ctx)
    blocks = [FigureBlock("convergence.png", lambda: F.convergence_figure(
        its, xi_0=(ctx.summary.get("settings") or {}).get("xi_0"), noise_floor=nf, noise_band=band,
        title=F.title_of(ctx.name, "convergence of the global CRE", ctx.summary.get("xi_T_final"))),
        "ξ_T after each iteration, against the target ξ_0 and, when known, the noise floor (the ξ_T the "
        "noise in the data alone gives: the updated model cannot go below it meaningfully).")]
    if nf is None:
        blocks.append(paragraph("The noise floor of these data is not known for this run.", "note"))
    else:
        blocks.append(paragraph(f"Noise floor: ξ_T = {nf:.3f} %"
                                + (f" (band {band[0]:.3f} to {band[1]:.3f} %)" if band else "")
                                + f"; final ξ_T = {ctx.summary.get('xi_T_final', float('nan')):.3f} %."
                                + (f" {verdict[0].upper()}{verdict[1:]}." if verdict else "")))
    return Section("convergence", "Convergence", blocks)


# ----------------------------------------------------------------------------------- parameters
def _at_bound(ctx: ReportContext) -> list[dict]:
    """Corrected parameters at a bound: result.json's ``at_bounds`` (with ``side`` and ``meaning``)
    and ``uncertainty[...]["at_bound"]`` when given, else from the parameters' bounds."""
    m = ctx.model
    s = ctx.summary
    final = s.get("parameters") or {}
    listed: dict = {}
    for key in ("at_bounds", "at_bound", "parameters_at_bound"):
        for x in s.get(key) or []:
            if isinstance(x, dict) and x.get("name"):
                listed[str(x["name"])] = {"name": str(x["name"]), "bound": x.get("side") or "a",
                                          "value": float(x.get("value", final.get(x["name"], float("nan")))),
                                          "meaning": x.get("meaning")}
            elif isinstance(x, str):
                listed[x] = {"name": x, "bound": "a", "value": float(final.get(x, float("nan")))}
    unc = s.get("uncertainty")
    if isinstance(unc, dict):
        for n, u in unc.items():
            if isinstance(u, dict) and u.get("at_bound") and n not in listed:
                listed[n] = {"name": n, "bound": str(u["at_bound"]), "value": float(final.get(n, float("nan")))}
    if m is not None:
        for p in m.parameters:
            if p.name not in final or p.name in listed:
                continue
            v = float(final[p.name])
            for b, side in ((p.lower, "lower"), (p.upper, "upper")):
                if np.isfinite(b) and abs(v - b) <= AT_BOUND * max(abs(b), abs(v), 1e-300):
                    listed[p.name] = {"name": p.name, "bound": side, "value": v}
                    break
    return list(listed.values())


def _interval(u) -> tuple:
    """(std, low, high) from one parameter's uncertainty entry (tolerant of the key names)."""
    if not isinstance(u, dict):
        return None, None, None
    std = u.get("std", u.get("sigma"))
    lo = hi = None
    for k in ("interval", "interval_95", "ci95", "ci_95", "confidence_interval"):
        if isinstance(u.get(k), (list, tuple)) and len(u[k]) == 2:
            lo, hi = u[k]
    if lo is None:
        lo, hi = u.get("lower", u.get("low")), u.get("upper", u.get("high"))
    return std, lo, hi


def parameters_section(ctx: ReportContext) -> Section | None:
    s = ctx.summary
    final = s.get("parameters")
    if final is None:
        return None
    init = s.get("initial_parameters", {})
    ref = s.get("reference", {})
    unc = s.get("uncertainty") or {}
    unc = unc.get("parameters", unc) if isinstance(unc, dict) else {}
    bounds = {p.name: p for p in ctx.model.parameters} if ctx.model is not None else {}
    at = {p["name"]: p["bound"] for p in _at_bound(ctx)}
    rows, rc = [], []
    for n, v in final.items():
        v0 = init.get(n)
        p = bounds.get(n)
        std, lo, hi = _interval(unc.get(n))
        row = [n, p.substructure if p is not None and p.substructure else "-", _f(v0, ".6g"), _f(v, ".6g"),
               _f(v / v0 if v0 else None, ".4f"),
               "-" if lo is None else f"{lo:.6g} to {hi:.6g}", _f(std, ".3g"),
               "-" if p is None else f"{p.lower:.4g} to {p.upper:.4g}",
               f"at its {at[n]} bound" if n in at else ""]
        if ref:
            r = ref.get(n)
            row += [_f(r, ".6g"), "-" if r is None or not r else f"{100 * (v - r) / r:+.2f}"]
        rows.append(row)
        rc.append("warn" if n in at else "")
    hdr = ["parameter", "substructure", "initial", "corrected", "corrected / initial", "95 % interval",
           "standard deviation", "allowed range", "warning"]
    cls = ["", "", "num", "num", "num", "num", "num", "num", ""]
    if ref:
        hdr += ["reference (planted)", "error [%]"]
        cls += ["num", "num"]
    blocks = []
    if rows:
        blocks.append(table(hdr, rows, caption="Corrected parameters", classes=cls, row_classes=rc))
    else:
        blocks.append(paragraph("No parameter was corrected."))
    if not unc:
        blocks.append(paragraph("Parameter intervals were not computed for this run.", "note"))
    pc = s.get("parameter_correlation")
    if isinstance(pc, dict) and 2 <= len(pc) <= 40:
        names = list(pc)
        C = np.array([[float((pc.get(a) or {}).get(b, 1.0 if a == b else np.nan)) for b in names] for a in names])
        if np.all(np.isfinite(C)):
            blocks.append(FigureBlock("parameter_correlation.png", lambda: F.correlation_figure(
                C, names, title=F.title_of(ctx.name, "correlation of the corrected parameters",
                                           s.get("xi_T_final"))),
                "Correlation of the corrected parameters from the curvature of J: values near ±1 mean the data "
                "determine their combination, not each one."))
    dropped = [n for it in s.get("iterations", []) for n, v in (it.get("support") or {}).items()
               if isinstance(v, dict) and not v.get("supported", True)]
    if dropped:
        blocks.append(paragraph("Put back to their initial values by the significance step (not supported by "
                                "the data): " + ", ".join(dropped)))
    return Section("parameters", "Parameters", blocks)


# ----------------------------------------------------------------------------------- structure
def structure_section(ctx: ReportContext) -> Section | None:
    g = _geometry(ctx)
    r = _result(ctx)
    if g is None or r is None:
        return None
    blocks = []
    what = "final model" if ctx.final is not None else "model"
    n_el = ctx.model.elements.n if ctx.model.elements is not None else -1
    maps = [(res, lab, fn) for res, lab, fn in ((ctx.initial, "initial model, all channels", "cre_map_initial.png"),
                                                (ctx.final, "final model", "cre_map.png"))
            if res is not None and res.element.size and res.element.shape[0] == n_el]
    if ctx.final is None and maps:
        maps = [(maps[0][0], "model", "cre_map.png")]
    flat = plane_of(g) is not None
    for res, lab, fn in maps:
        e = np.asarray(res.element_T, float)
        share = 100 * e / (e.sum() if e.sum() > 0 else 1.0)
        blocks.append(FigureBlock(fn, lambda share=share, lab=lab, res=res: error_map_figure(
            g, share, title=F.title_of(ctx.name, f"CRE error map, {lab}", res.xi_T)),
            f"Each element's share of the CRE, {lab} (log colour scale), "
            + ("in the structure's plane" if flat else "from three viewpoints")
            + ": dark elements carry the error." + (" The same values are in final_cre_map.vtu for ParaView."
                                                    if fn == "cre_map.png" and ctx.extra.get("vtu") else "")))
        top = np.argsort(-share)[:10]
        blocks.append(table(["element", "substructure", "share of the CRE [%]"],
                            [[str(res.element_ids[i]), ctx.model.substructures[int(ctx.model.elements.substructure[i])],
                              f"{share[i]:.2f}"] for i in top],
                            caption=f"The 10 elements with the largest share, {lab}", classes=["num", "", "num"]))
    d = _final_data(ctx)
    c = r.correlation
    if d is not None and c is not None and c.model_shapes is not None and d.sensors.n == c.model_shapes.shape[0]:
        n = min(d.n_modes, 6)
        ut = d.displacement_shapes()[:, :n]
        phi = np.full(ut.shape, np.nan)
        caps = []
        rows = {int(t): k for k, t in enumerate(c.pairing.test_index)}
        for j in range(n):
            if j in rows:
                k = rows[j]
                phi[:, j] = np.real(c.model_shapes[:, int(c.pairing.model_index[k])])
                caps.append(f"mode {d.mode_labels[j]}: {c.pairing.f_test[k]:.4g} Hz test, "
                            f"{c.pairing.f_model[k]:.4g} Hz model, MAC {c.pairing.mac[k]:.2f}")
            else:
                caps.append(f"mode {d.mode_labels[j]}: {d.frequencies_hz[j]:.4g} Hz, no model partner")
        blocks.append(FigureBlock("mode_shapes.png", lambda: mode_shapes_figure(
            g, d.sensors, ut, phi, caps, title=F.title_of(ctx.name, f"measured and {what} mode shapes at the "
                                                          "sensors", r.xi_T)),
            "Measured (blue dots) and paired model (orange crosses, scaled to the measured shape) displacements "
            "at the sensor nodes, magnified; grey: the undeformed structure"
            + ("." if plane_of(g, d.sensors) is not None else "; red segments join measured and model points.")
            + (f" The first {n} of {d.n_modes} modes." if d.n_modes > n else "")))
    return Section("structure", "Pictures of the structure", blocks) if blocks else None


# ----------------------------------------------------------------------------------- provenance
def provenance_section(ctx: ReportContext) -> Section:
    from .provenance import provenance

    pv = provenance(ctx.inputs)
    blocks = [definition_list([(k, v) for k, v in pv.items() if k != "inputs"])]
    rows = [[i["label"], i.get("path") or "(generated)", i.get("bytes", "-"), i.get("sha256", "-")]
            for i in pv["inputs"]]
    if rows:
        blocks.append(table(["input", "file", "size [bytes]", "SHA-256"], rows, caption="Inputs",
                            classes=["", "", "num", ""]))
    return Section("provenance", "Provenance", blocks)


def _frf_section(ctx: ReportContext) -> Section | None:
    from .frf import frf_section

    return frf_section(ctx)


SECTIONS = (study_section, warnings_section, correlation_section, sensors_section, localisation_section,
            convergence_section, parameters_section, _frf_section, structure_section, provenance_section)
