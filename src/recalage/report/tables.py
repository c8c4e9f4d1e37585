"""Plain-text tables of CRE results and updating histories (the paper's Tables 1, 3 and 4)."""

from __future__ import annotations

import numpy as np

from ..text import text_table
from ..cre.problem import CREResult


def _f(v, fmt):
    return "-" if v is None else format(v, fmt)


def mode_table(result: CREResult, title: str | None = None) -> str:
    """Per mode: f_test, f_model, Delta f [%], MAC, xi [%]; then xi_T."""
    rows = [[r["mode"], _f(r["f_test"], ".4g"), _f(r["f_model"], ".4g"), _f(r["delta_f"], "+.2f"),
             _f(r["mac"], ".3f"), _f(r["xi"], ".2f")] for r in result.mode_table_rows()]
    t = text_table(["mode", "f_test [Hz]", "f_model [Hz]", "df [%]", "MAC", "xi [%]"], rows, title)
    return t + f"\nxi_T = {result.xi_T:.3f} %"


def frf_line_table(result, title: str | None = None) -> str:
    """Per frequency line of an FRF result (:class:`recalage.cre.forced.ForcedCREResult`): f [Hz],
    xi [%] over the excitations and per excitation; then xi_T and the force indicator per excitation."""
    lines = np.unique(result.case_line)
    labels = [str(x) for x in result.excitation_labels]
    f = np.asarray(result.f_test).reshape(-1)
    xi_line = result.line_xi()
    rows = []
    for k in lines:
        cases = np.nonzero(result.case_line == k)[0]
        per = {int(result.case_excitation[j]): float(result.xi[j]) for j in cases}
        rows.append([str(int(k) + 1), f"{f[cases[0]]:.4g}", f"{xi_line[k]:.2f}"]
                    + [_f(per.get(e), ".2f") for e in range(len(labels))])
    t = text_table(["line", "f [Hz]", "xi [%]"] + [f"xi {x} [%]" for x in labels], rows, title)
    force = ", ".join(f"{x} {v:.3e}" for x, v in zip(labels, result.force_T))
    return t + f"\nxi_T = {result.xi_T:.3f} %; force indicator (a badly placed or measured force): {force}"


def contribution_table(labels, values, title: str, *, top: int | None = None, what: str = "group") -> str:
    """Labels by decreasing contribution, with the share of the total."""
    v = np.asarray(values, float)
    order = np.argsort(-v)
    if top is not None:
        order = order[:top]
    tot = v.sum() if v.sum() > 0 else 1.0
    rows = [[str(labels[i]), f"{v[i]:.4e}", f"{100 * v[i] / tot:.1f}"] for i in order]
    return text_table([what, "contribution", "share [%]"], rows, title)


def history_table(iterations) -> str:
    """The paper's Table 3: xi and Delta f per mode over the iterations; then Table 4."""
    n_modes = len(iterations[0].result.f_test)
    header = ["mode"]
    for it in iterations:
        header += [f"xi[{it.number}]", f"df[{it.number}]"]
    rows = []
    tabs = [it.result.mode_table_rows() for it in iterations]
    for j in range(n_modes):
        row = [tabs[0][j]["mode"]]
        for t in tabs:
            row += [_f(t[j]["xi"], ".2f"), _f(t[j]["delta_f"], "+.2f")]
        rows.append(row)
    rows.append(["xi_T"] + sum([[f"{it.xi_T:.2f}", ""] for it in iterations], []))
    t3 = text_table(header, rows, "Table 3: CRE [%] and frequency error [%] per mode and iteration")
    names = list(dict.fromkeys(n for it in iterations for n in it.corrected))
    rows4 = []
    v0 = iterations[0].parameters
    for n in names:
        row = [n]
        for it in iterations:
            row.append(f"{it.parameters[n] / v0[n]:.3f}" if n in it.corrected or it.number == 0 else "")
        rows4.append(row)
    rows4.append(["xi_T [%]"] + [f"{it.xi_T:.2f}" for it in iterations])
    t4 = text_table(["parameter"] + [str(it.number) for it in iterations], rows4,
                    "Table 4: parameters corrected (fractions of the initial values) per iteration")
    return t3 + "\n\n" + t4


def correction_table(initial: dict, final: dict, reference: dict | None = None, uncertainty=None) -> str:
    """The paper's Table 1: initial value, correction, corrected value, reference.

    With ``uncertainty`` (a :class:`recalage.updating.uncertainty.ParameterUncertainty`), the
    standard deviation [%] and the 95 % interval of each corrected value ("at bound" where the
    parameter ended at a bound)."""
    rows = []
    unc = {} if uncertainty is None else uncertainty.to_dict()
    for n, v in final.items():
        v0 = initial[n]
        ref = None if not reference else reference.get(n)
        row = [n, f"{v0:.6g}", f"{v / v0:.4f}" if v0 else "-", f"{v:.6g}"]
        if uncertainty is not None:
            u = unc.get(n)
            if u is None:
                row += ["-", "-"]
            elif u["std"] is None:
                row += ["-", f"at {u['at_bound']} bound"]
            else:
                row += [f"{100 * u['std'] / abs(v):.2f}" if v else f"{u['std']:.3g}", f"[{u['low']:.6g}, {u['high']:.6g}]"]
        row += ["-" if ref is None else f"{ref:.6g}", "-" if ref is None else f"{100 * (v - ref) / ref:+.2f}"]
        rows.append(row)
    head = ["parameter", "initial", "correction", "corrected"]
    if uncertainty is not None:
        head += ["std [%]", "95 % interval"]
    return text_table(head + ["reference", "error [%]"], rows, "Table 1: minimisation results")
