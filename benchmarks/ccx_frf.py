"""recalage's direct FRF against CalculiX's ``*STEADY STATE DYNAMICS`` on the same Nastran shell deck.

The deck (``bdf_shell_decks.plate``: a 1 m x 0.6 m x 5 mm aluminium plate clamped along one
edge, CQUAD4) is read by :func:`recalage.io.bdf.read_bdf` and converted for ccx by
``ccx_from_bdf.py`` (S8R). Damping on both sides, proportional so that ccx's modal superposition
and recalage's direct solve describe the same structure:

- ``structural``: loss factor eta on the whole plate; recalage D = eta K
  (:func:`recalage.model.damping.with_loss_factors`), ccx ``*DAMPING, STRUCTURAL=eta``;
- ``rayleigh``: C = alpha M + beta K; recalage :func:`~recalage.model.damping.with_rayleigh`,
  ccx ``*MODAL DAMPING, RAYLEIGH``.

A unit force in z at a free corner, displacements in z at three grids. ccx solves a
``*FREQUENCY`` step (``n_modes`` modes, STORAGE=YES, the load with magnitude zero as its manual
asks for shell nodes) and a ``*STEADY STATE DYNAMICS`` step over the band; its frequency points
include its eigenfrequencies. recalage solves :func:`recalage.fe.frf.direct_response` (one complex
factorisation per frequency) at ccx's frequencies and at its own eigenfrequencies.

The two meshes do not give the same eigenfrequencies (flat MITC4 against S8R expanded into
C3D20R solids: about 1 %), and near a resonance an FRF moves by its half-power bandwidth (eta)
for such a shift, so the comparison is made where it means something: the resonance
frequencies, the FRF at each side's own resonance (magnitude and phase), and the FRF between
the resonances (ccx's midway points).

Run: ``.venv/bin/python benchmarks/ccx_frf.py [--damping structural|rayleigh] [--keep DIR]``
(needs ``ccx`` on PATH: ``apt-get install -y calculix-ccx``).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bdf_shell_decks as decks  # noqa: E402
from ccx_from_bdf import convert  # noqa: E402
from ccx_run import parse_frequencies  # noqa: E402

ETA = 0.02
ALPHA, BETA = 1.0, 4.0e-5


@dataclass(frozen=True)
class FRFComparison:
    """The FRFs of both codes on one deck.

    Attributes
    ----------
    f_ccx : ndarray, shape (k,)
        ccx's frequency points [Hz].
    h_ccx, h_ours : ndarray, complex, shape (n_out, k)
        Receptances [m/N] of ccx and of recalage at ``f_ccx``.
    modes_ccx, modes_ours : ndarray, shape (n_band,)
        Eigenfrequencies [Hz] in the band, each side's own.
    peak_ccx, peak_ours : ndarray, complex, shape (n_out, n_band)
        Receptances at each side's own eigenfrequencies.
    between : ndarray of int
        Indices of ``f_ccx`` midway between two eigenfrequencies.
    outputs : tuple of int
        The grids observed.
    h_truncated : ndarray, complex, shape (n_out, k)
        recalage's modal superposition of as many modes as ccx's, without residual flexibility
        (what ccx's modal steady state leaves out, on recalage's mesh).
    """

    f_ccx: np.ndarray
    h_ccx: np.ndarray
    h_ours: np.ndarray
    modes_ccx: np.ndarray
    modes_ours: np.ndarray
    peak_ccx: np.ndarray
    peak_ours: np.ndarray
    between: np.ndarray
    outputs: tuple
    h_truncated: np.ndarray


def parse_ssd(dat_text: str, nodes) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies (k,), z displacements (n_nodes, k) complex) of a ccx steady-state ``job.dat``.

    Each frequency prints two blocks "displacements ... and time f": the real part, then the
    imaginary part.
    """
    blocks = re.split(r"\n\s*displacements \(vx,vy,vz\) for set \S+ and time\s+", dat_text)[1:]
    freqs, vals = [], []
    for b in blocks:
        lines = b.strip().splitlines()
        f = float(lines[0].split()[0])
        row = {}
        for ln in lines[1:]:
            p = ln.split()
            if len(p) == 4:
                try:
                    row[int(p[0])] = float(p[3])
                except ValueError:
                    break
            elif p:
                break
        freqs.append(f)
        vals.append([row[int(n)] for n in nodes])
    freqs = np.array(freqs)
    vals = np.array(vals).T
    if freqs.size % 2:
        raise ValueError("odd number of steady-state blocks (real and imaginary parts expected)")
    f = freqs[0::2]
    if not np.allclose(f, freqs[1::2]):
        raise ValueError("real and imaginary blocks of the steady-state output do not pair")
    return f, vals[:, 0::2] + 1j * vals[:, 1::2]


def ssd_deck(ccx_text: str, load_node: int, outputs, damping: str, n_modes: int, band) -> str:
    """The converted ``*FREQUENCY`` deck turned into a frequency + steady-state dynamics deck."""
    head, _, _ = ccx_text.partition("*STEP")
    if damping == "structural":
        m = re.search(r"\*DENSITY\n[^\n]*\n", head)
        if m is None:
            raise ValueError("the converted deck has no *DENSITY card")
        head = head[:m.end()] + f"*DAMPING, STRUCTURAL={ETA}\n" + head[m.end():]
        damp = ""
    else:
        damp = f"*MODAL DAMPING, RAYLEIGH\n, , {ALPHA}, {BETA}\n"
    out = ", ".join(str(int(n)) for n in outputs)
    return (head + f"*NSET, NSET=OUT\n{out}\n"
            f"*STEP\n*FREQUENCY, STORAGE=YES\n{n_modes}\n*CLOAD\n{load_node}, 3, 0.\n*END STEP\n"
            f"*STEP\n*STEADY STATE DYNAMICS\n{band[0]}, {band[1]}, 5, 1.\n{damp}"
            f"*CLOAD, LOAD CASE=1\n{load_node}, 3, 1.\n*NODE PRINT, NSET=OUT\nU\n*END STEP\n")


def compare(workdir: str | None = None, *, damping: str = "structural", ns: int = 16, nt: int = 10,
            n_modes: int = 40, band=(2.0, 150.0), ccx: str = "ccx") -> FRFComparison:
    """Run both codes on the plate deck (see the module's docstring)."""
    from recalage.fe import modes
    from recalage.fe.frf import direct_response, modal_response
    from recalage.io.bdf import read_bdf
    from recalage.measurement.modal_data import Sensors
    from recalage.model.damping import damping_matrices, with_loss_factors, with_rayleigh

    tmp = workdir or tempfile.mkdtemp(prefix="recalage-ccx-frf-")
    os.makedirs(tmp, exist_ok=True)
    path = decks.write_deck(os.path.join(tmp, "plate.bdf"), decks.plate(ns, nt))
    ids = np.arange(1, (ns + 1) * (nt + 1) + 1).reshape(ns + 1, nt + 1)
    load = int(ids[-1, -1])                                       # free corner
    outputs = (int(ids[-1, -1]), int(ids[-1, 0]), int(ids[ns // 2, nt // 2]))
    # ccx
    text = ssd_deck(convert(path, n_modes=n_modes).text, load, outputs, damping, n_modes, band)
    with open(os.path.join(tmp, "job.inp"), "w") as fh:
        fh.write(text)
    env = dict(os.environ, OMP_NUM_THREADS=os.environ.get("OMP_NUM_THREADS", "1"))
    proc = subprocess.run([ccx, "-i", "job"], cwd=tmp, capture_output=True, text=True, env=env, timeout=900)
    dat = os.path.join(tmp, "job.dat")
    if proc.returncode != 0 or "*ERROR" in proc.stdout or not os.path.exists(dat):
        raise RuntimeError(f"ccx failed in {tmp}:\n{proc.stdout[-2000:]}")
    with open(dat) as fh:
        dat_text = fh.read()
    f_ccx, h_ccx = parse_ssd(dat_text, outputs)
    fm_ccx = parse_frequencies(dat_text)
    # recalage
    model = read_bdf(path, parameters=()).model
    model = with_loss_factors(model, ETA) if damping == "structural" else with_rayleigh(model, ALPHA, BETA)
    C, D = damping_matrices(model)
    K, M = model.stiffness(), model.mass()
    z = np.array([[0.0, 0.0, 1.0]])
    Pi = Sensors([str(n) for n in outputs], np.array(outputs), np.repeat(z, len(outputs), 0)).observation(model.dofmap)
    F = Sensors(["F"], np.array([load]), z).observation(model.dofmap).T
    fm_ours = modes(K, M, 12).frequencies_hz
    lo, hi = band
    in_band = lambda f: f[(f > lo) & (f < hi)]  # noqa: E731
    m_ccx, m_ours = in_band(fm_ccx), in_band(fm_ours)
    k = min(m_ccx.size, m_ours.size)
    m_ccx, m_ours = m_ccx[:k], m_ours[:k]
    h_ours = direct_response(K, M, F, f_ccx, C=C, D=D, observe=Pi).response[:, 0, :]
    peak_ours = direct_response(K, M, F, m_ours, C=C, D=D, observe=Pi).response[:, 0, :]
    md = modes(K, M, n_modes)
    if damping == "structural":
        trunc = modal_response(md, F, f_ccx, loss_factor=ETA, observe=Pi)
    else:
        w = np.sqrt(md.omega2)
        trunc = modal_response(md, F, f_ccx, damping_ratio=ALPHA / (2 * w) + BETA * w / 2, observe=Pi)
    peak_ccx = np.column_stack([h_ccx[:, int(np.argmin(np.abs(f_ccx - f)))] for f in m_ccx])
    mids = 0.5 * (m_ccx[:-1] + m_ccx[1:])
    between = np.array([int(np.argmin(np.abs(f_ccx - f))) for f in mids], dtype=np.int64)
    if workdir is None:
        shutil.rmtree(tmp, ignore_errors=True)
    return FRFComparison(f_ccx, h_ccx, h_ours, m_ccx, m_ours, peak_ccx, peak_ours, between, outputs,
                         trunc.response[:, 0, :])


def report(c: FRFComparison, damping: str) -> str:
    lines = [f"plate deck, {damping} damping ({'eta = %g' % ETA if damping == 'structural' else 'alpha = %g /s, beta = %g s' % (ALPHA, BETA)}), "
             f"unit force z at grid {c.outputs[0]}, receptances z at grids {', '.join(map(str, c.outputs))}"]
    lines.append("  mode  f recalage [Hz]  f ccx [Hz]  diff [%]   |H| at own resonance, recalage/ccx - 1 [%] per grid"
                 "   phase difference [deg] per grid")
    for j in range(c.modes_ccx.size):
        ok = np.abs(c.peak_ccx[:, j]) > 1e-3 * np.abs(c.peak_ccx).max()
        amp = np.where(ok, 100 * (np.abs(c.peak_ours[:, j]) / np.abs(c.peak_ccx[:, j]) - 1), np.nan)
        ph = np.where(ok, np.degrees(np.angle(c.peak_ours[:, j] / c.peak_ccx[:, j])), np.nan)
        lines.append(f"  {j + 1:4d}  {c.modes_ours[j]:14.3f}  {c.modes_ccx[j]:10.3f}  {100 * (c.modes_ours[j] / c.modes_ccx[j] - 1):+8.2f}"
                     f"   {'  '.join(f'{a:+7.2f}' for a in amp)}      {'  '.join(f'{p:+6.2f}' for p in ph)}")
    lines.append("  between resonances (ccx's midway points): f [Hz], |H| recalage/ccx - 1 [%] per grid, phase diff [deg];"
                 " recalage truncated to ccx's modes / recalage direct - 1 [%] per grid")
    for i in c.between:
        a = 100 * (np.abs(c.h_ours[:, i]) / np.abs(c.h_ccx[:, i]) - 1)
        ph = np.degrees(np.angle(c.h_ours[:, i] / c.h_ccx[:, i]))
        tr = 100 * (np.abs(c.h_truncated[:, i]) / np.abs(c.h_ours[:, i]) - 1)
        lines.append(f"    {c.f_ccx[i]:9.3f}   {'  '.join(f'{x:+7.2f}' for x in a)}      {'  '.join(f'{p:+6.2f}' for p in ph)}"
                     f"      {'  '.join(f'{x:+6.2f}' for x in tr)}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--damping", choices=("structural", "rayleigh", "both"), default="both")
    ap.add_argument("--keep", help="directory kept with the decks and ccx's outputs")
    a = ap.parse_args(argv)
    if shutil.which("ccx") is None:
        print("ccx is not on PATH (apt-get install -y calculix-ccx)")
        return 1
    for d in (("structural", "rayleigh") if a.damping == "both" else (a.damping,)):
        c = compare(None if a.keep is None else os.path.join(a.keep, d), damping=d)
        print(report(c, d))
    return 0


if __name__ == "__main__":
    sys.exit(main())
