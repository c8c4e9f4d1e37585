"""The FRF part of a report: measured against model FRFs before and after, the error per frequency line.

:func:`frf_section` is a report section (:mod:`recalage.report.html`) that appears when the test
is FRF data; its figures are computed from the result objects (the model FRFs by one direct
frequency response of the initial and the final model).
"""

from __future__ import annotations

import numpy as np

from . import figures as F
from .html import FigureBlock, ReportContext, Section, paragraph, table


def model_frf(model, values, data, frequencies_hz) -> np.ndarray:
    """The model's FRFs at the data's channels and excitations, in the data's units, (m, n_exc, n_f)."""
    from ..fe.frf import direct_response
    from ..model.damping import damping_matrices

    C, D = damping_matrices(model, values)
    Pi = data.sensors.observation(model.dofmap)
    r = direct_response(model.stiffness(values), model.mass(values), data.load_matrix(model.dofmap),
                        frequencies_hz, C=C, D=D, observe=Pi)
    return r.in_units(data.quantity)


def frf_overlay_figure(f_dense, before, after, f_meas, meas, labels, excitation: str, *, title: str, unit: str,
                       labels_of: tuple = ("initial model", "updated model")):
    """|H| of a few channels: measured points, initial and final model curves (log scale); a curve whose
    label in ``labels_of`` is None is not drawn (an evaluation has one model)."""
    n = len(labels)
    fig, axes = F.new_figure(8.5, 1.9 * n + 0.6, nrows=n, ncols=1, sharex=True, squeeze=False)
    for k, ax in enumerate(axes[:, 0]):
        if labels_of[1] is None:
            ax.semilogy(f_dense, np.abs(before[k]), color=F.C_MODEL, lw=1.2, label=labels_of[0])
        else:
            ax.semilogy(f_dense, np.abs(before[k]), color=F.C_OTHER, lw=1, label=labels_of[0])
            ax.semilogy(f_dense, np.abs(after[k]), color=F.C_MODEL, lw=1.2, label=labels_of[1])
        ax.semilogy(f_meas, np.abs(meas[k]), "o", ms=3.5, color=F.C_TEST, label="measured (lines used)")
        ax.set_ylabel(f"channel {labels[k]}\n|FRF| [{unit}]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel(f"frequency [Hz]  (excitation {excitation})")
    fig.suptitle(title, fontsize=10)
    return fig


def line_error_figure(freqs, per_sub, substructures, xi_line, *, title: str):
    """The CRE per frequency line (bars) and each substructure's share of it (stacked)."""
    fig, ax = F.new_figure(8.5, 3.6)
    x = np.arange(len(freqs))
    bottom = np.zeros(len(freqs))
    share = per_sub / np.maximum(per_sub.sum(axis=0, keepdims=True), 1e-300) * xi_line[None, :]
    cmap = __import__("matplotlib").colormaps["tab20"]
    for s, row in enumerate(share):
        if np.max(row) < 0.02 * np.max(xi_line):
            continue
        ax.bar(x, row, bottom=bottom, color=cmap(s % 20), label=str(substructures[s]))
        bottom += row
    ax.plot(x, xi_line, "k_", ms=14, label="CRE of the line")
    ax.set_xticks(x, [f"{v:.4g}" for v in freqs], rotation=60, fontsize=7)
    ax.set_xlabel("frequency line [Hz]")
    ax.set_ylabel("CRE of the line [%]\n(split by substructure)")
    ax.legend(fontsize=7, ncol=4)
    ax.set_title(title, fontsize=10)
    return fig


def _line_shares(res):
    """Per line: xi [%] and the substructure contributions (n_sub, n_lines) weighted over excitations."""
    nl = int(res.case_line.max()) + 1
    w = res.weights
    sub = np.zeros((res.substructure.shape[0], nl))
    for j in range(res.case_line.size):
        sub[:, res.case_line[j]] += w[j] * res.substructure[:, j]
    den = np.bincount(res.case_line, w, minlength=nl)
    return res.line_xi(), sub / den[None, :]


#: units of an FRF per quantity measured
FRF_UNITS = {"displacement": "m/N", "velocity": "m/s/N", "acceleration": "m/s²/N"}


def _dense_lines(f: np.ndarray) -> np.ndarray:
    """400 lines over and around the measured ones (with them), for the model curves."""
    f_dense = np.linspace(max(f.min() * 0.5, f.min() - 0.1 * (f.max() - f.min())), f.max() * 1.05, 400)
    return np.unique(np.concatenate([f_dense, f]))


def _intro(data, models: str, whose: str):
    """The section's first paragraph: what the FRFs are; ``models``: which model FRFs are drawn."""
    return paragraph(f"{data.n_freq} frequency lines, {data.n_excitations} excitations "
                     f"({', '.join(data.excitations.labels)}), {data.sensors.n} channels, {data.quantity} per "
                     f"force; estimator {data.estimator}. Model FRFs from a direct frequency response of the "
                     f"{models} ({whose} damping included).")


def _overlays(ctx: ReportContext, data, f_dense, H0, H1, pick, xi_T, caption: str, **kw) -> list:
    """One overlay figure per excitation: the ``pick`` channels, measured and model (``H0``, ``H1``)."""
    blocks = []
    f = data.frequencies_hz
    for e in range(data.n_excitations):
        lab = data.excitations.labels[e]
        blocks.append(FigureBlock(f"frf_overlay_{lab}.png", lambda e=e, lab=lab: frf_overlay_figure(
            f_dense, H0[pick, e], H1[pick, e], f, data.frf[pick, e], data.sensors.labels[pick], lab,
            title=F.title_of(ctx.name, f"measured and model FRFs, excitation {lab}", xi_T),
            unit=FRF_UNITS[data.quantity], **kw),
            caption.format(lab=lab)))
    return blocks


def _force_table(data, results: dict):
    """The force indicator of each excitation, one column per result (``{"initial": res, ...}``)."""
    head = ["excitation"] + [f"force indicator{f' ({k})' if k else ''}" for k in results]
    rows = [[l] + [f"{r.force_T[i]:.3g}" for r in results.values()] for i, l in enumerate(data.excitations.labels)]
    return table(head, rows, caption="Misfit of the measured force amplitudes (a badly placed or measured force "
                                     "stands out)", classes=[""] + ["num"] * len(results))


def frf_section(ctx: ReportContext) -> Section | None:
    """Measured vs model FRFs and the error per frequency line (FRF tests only)."""
    from ..measurement.frf_data import FRFData

    data = ctx.data
    if not isinstance(data, FRFData) or ctx.model is None:
        return None
    if ctx.update is None:
        return _evaluation_section(ctx, data) if hasattr(ctx.initial, "case_line") else None
    up = ctx.update
    fdata = up.problem.data if getattr(up, "problem", None) is not None else data
    res0, res1 = up.initial.result, up.final.result
    v0 = np.array([up.initial.parameters[n] for n in ctx.model.parameter_names], float)
    v1 = np.asarray(up.values, float)
    f = fdata.frequencies_hz
    f_dense = _dense_lines(f)
    H0 = model_frf(ctx.model, v0, fdata, f_dense)
    H1 = model_frf(ctx.model, v1, fdata, f_dense)
    flagged = [s for a in (ctx.summary.get("sensor_actions") or []) for s in a["sensors"]]
    order = list(np.argsort(-res1.sensor_T))
    pick = [i for i, l in enumerate(fdata.sensors.labels) if l in flagged][:2]
    pick += [i for i in order if i not in pick][: 4 - len(pick)]
    blocks = [_intro(fdata, "initial and the updated model", "their")]
    blocks += _overlays(ctx, fdata, f_dense, H0, H1, pick, res1.xi_T,
                        "Modulus of the FRFs of the channels with the largest misfit (and any corrected channel) for "
                        "excitation {lab}: measured at the lines used, initial and updated model.")
    for tag, res in (("initial", res0), ("final", res1)):
        xi_line, sub = _line_shares(res)
        blocks.append(FigureBlock(f"frf_lines_{tag}.png", lambda xi_line=xi_line, sub=sub, res=res, tag=tag:
                                  line_error_figure(f, sub, res.substructure_names, xi_line,
                                                    title=F.title_of(ctx.name, f"CRE per frequency line, {tag} model",
                                                                     res.xi_T)),
                                  f"The CRE of each frequency line over the excitations ({tag} model), split by "
                                  "substructure: which lines, and where in the structure, the model misses."))
    blocks.append(_force_table(fdata, {"initial": res0, "final": res1}))
    return Section("frf", "FRFs: test against model", blocks)


def _evaluation_section(ctx: ReportContext, data) -> Section:
    """The FRF section of an evaluation (no update): measured against the model, the error per line."""
    res = ctx.initial
    f = data.frequencies_hz
    f_dense = _dense_lines(f)
    v = np.array([res.parameters[n] for n in ctx.model.parameter_names], float) if res.parameters else None
    H = model_frf(ctx.model, v, data, f_dense)
    pick = list(np.argsort(-res.sensor_T))[:4]
    blocks = [_intro(data, "model evaluated", "its")]
    blocks += _overlays(ctx, data, f_dense, H, H, pick, res.xi_T,
                        "Modulus of the FRFs of the channels with the largest misfit for excitation {lab}: measured "
                        "at the lines used, and the model.", labels_of=("model", None))
    xi_line, sub = _line_shares(res)
    blocks.append(FigureBlock("frf_lines.png", lambda: line_error_figure(
        f, sub, res.substructure_names, xi_line, title=F.title_of(ctx.name, "CRE per frequency line", res.xi_T)),
        "The CRE of each frequency line over the excitations, split by substructure: which lines, and where "
        "in the structure, the model misses."))
    blocks.append(_force_table(data, {"": res}))
    return Section("frf", "FRFs: test against model", blocks)
