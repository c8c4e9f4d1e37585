"""Frequencies of a Nastran shell deck: recalage's BDF reader against CalculiX on the same model.

The deck is read by :func:`recalage.io.bdf.read_bdf` (recalage's frequencies) and converted by
``ccx_from_bdf.py`` into a CalculiX deck (S8R by default) that ``ccx`` solves; the table lists
both sets and their differences. Rigid-body modes (frequency below 1e-3 of the highest computed,
on each side separately, or ``--rigid N``) are dropped on both sides before comparing.

Run::

    .venv/bin/python benchmarks/bdf_vs_calculix.py deck.bdf [--modes 10] [--element S8R|S8|S4|S4R]
        [--mass deck|coupled|lumped] [--keep DIR] [--rigid N]

``--mass deck`` (default) keeps the deck's convention (lumped unless PARAM COUPMASS > 0, as
Nastran); ccx always uses consistent mass, so ``--mass coupled`` compares like with like.
Needs ``ccx`` on PATH (Debian: ``apt-get install -y calculix-ccx``).
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import sys
import time
from dataclasses import dataclass, field

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ccx_from_bdf import CcxDeck, NotConvertible, convert  # noqa: E402
from ccx_run import run_ccx  # noqa: E402

from recalage.errors import InputError  # noqa: E402

RIGID_RATIO = 1e-3


@dataclass(frozen=True)
class Comparison:
    """recalage and ccx frequencies of one deck (elastic modes only).

    Attributes
    ----------
    ours, theirs : ndarray, shape (n,)
        Frequencies [cycles per time unit of the deck] of recalage and of ccx.
    rigid_ours, rigid_theirs : int
        Rigid-body modes dropped on each side.
    deck : CcxDeck
        The converted deck (its notes list the convention differences).
    mass : str
        recalage's mass convention ("lumped" or "coupled").
    seconds : dict
        CPU and wall seconds of each side.
    """

    ours: np.ndarray
    theirs: np.ndarray
    rigid_ours: int
    rigid_theirs: int
    deck: CcxDeck
    mass: str
    seconds: dict = field(default_factory=dict)

    @property
    def differences(self) -> np.ndarray:
        """recalage / ccx - 1, per mode."""
        return self.ours / self.theirs - 1


def _rigid(f: np.ndarray, n_rigid: int | None) -> int:
    if n_rigid is not None:
        return int(n_rigid)
    return int(np.sum(f < RIGID_RATIO * f.max())) if f.size and f.max() > 0 else 0


def recalage_frequencies(path, n: int, mass: str | None = None, spc_id: int | None = None):
    """(frequencies (n,), BdfResult) of a deck read by recalage."""
    from recalage.fe import modes
    from recalage.io.bdf import read_bdf

    r = read_bdf(path, mass=mass, spc_id=spc_id, parameters=())
    m = r.model
    return modes(m.stiffness(), m.mass(), min(n, m.n_dof - 1)).frequencies_hz, r


def compare(path, *, n_modes: int = 6, element: str = "S8R", mass: str | None = None,
            workdir: str | None = None, ccx: str = "ccx", n_rigid: int | None = None,
            rbe2_rotations: str = "refuse") -> Comparison:
    """recalage's and ccx's first ``n_modes`` elastic frequencies of a Nastran deck.

    Parameters
    ----------
    path : path-like
        Nastran deck with shells.
    n_modes : int
        Elastic modes compared (``n_rigid``, default 6, more are computed on each side for
        possible rigid-body modes).
    element : str
        ccx element of the CQUAD4 (see :func:`ccx_from_bdf.convert`).
    mass : {None, "lumped", "coupled"}
        recalage's mass (None: the deck's PARAM COUPMASS).
    workdir : str, optional
        Directory kept with ``job.inp`` and ccx's outputs.
    n_rigid : int, optional
        Rigid-body modes to drop on both sides (default: detected).
    rbe2_rotations : {"refuse", "free"}
        See :func:`ccx_from_bdf.convert`.
    """
    c0, w0 = time.process_time(), time.perf_counter()
    extra = 6 if n_rigid is None else int(n_rigid)
    f_ours, res = recalage_frequencies(path, n_modes + extra, mass)
    c1, w1 = time.process_time(), time.perf_counter()
    deck = convert(path, element=element, n_modes=n_modes + extra, spc_id=res.conventions["spc_id"],
                   rbe2_rotations=rbe2_rotations)
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    f_ccx = run_ccx(deck.text, workdir, ccx)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    c2, w2 = time.process_time(), time.perf_counter()
    ro, rt = _rigid(f_ours, n_rigid), _rigid(f_ccx, n_rigid)
    a, b = f_ours[ro: ro + n_modes], f_ccx[rt: rt + n_modes]
    k = min(len(a), len(b))
    return Comparison(a[:k], b[:k], ro, rt, deck, "lumped" if res.conventions["lumped"] else "coupled",
                      dict(recalage_cpu=c1 - c0, recalage_wall=w1 - w0, ccx_wall=w2 - w1, convert_cpu=c2 - c1,
                           ccx_cpu=(r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)))


def table(cmp: Comparison, title: str = "") -> str:
    """The side-by-side table of a comparison."""
    d = cmp.deck
    out = []
    if title:
        out.append(title)
    out.append(f"  ccx: {d.n_nodes} nodes ({d.n_grids} grids), elements {d.elements}, {d.sections} shell sections, "
               f"{d.orientations} orientations, {d.boundary} fixed DOF")
    out.append(f"  recalage mass: {cmp.mass}; ccx: consistent; rigid modes dropped: recalage {cmp.rigid_ours}, "
               f"ccx {cmp.rigid_theirs}")
    for n in d.notes:
        out.append(f"  note: {n}")
    out.append("  mode   recalage        ccx             diff [%]")
    for k, (a, b) in enumerate(zip(cmp.ours, cmp.theirs)):
        out.append(f"  {k + 1:4d}   {a:<14.6g}  {b:<14.6g}  {100 * (a / b - 1):+8.3f}")
    if len(cmp.ours):
        sec = cmp.seconds
        out.append(f"  max |diff| {100 * np.abs(cmp.differences).max():.3f} %   (recalage {sec['recalage_cpu']:.1f} s "
                   f"CPU, {cmp.seconds['recalage_wall']:.1f} s wall; ccx {cmp.seconds['ccx_cpu']:.1f} s CPU, "
                   f"{cmp.seconds['ccx_wall']:.1f} s wall)")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("decks", nargs="+", help="Nastran decks (.bdf/.dat)")
    ap.add_argument("--modes", type=int, default=10, help="elastic modes compared (default 10)")
    ap.add_argument("--element", default="S8R", choices=["S8R", "S8", "S4", "S4R"], help="ccx element of CQUAD4")
    ap.add_argument("--mass", default="deck", choices=["deck", "coupled", "lumped"],
                    help="recalage's mass matrix (deck: PARAM COUPMASS, lumped by default)")
    ap.add_argument("--keep", help="directory where the ccx decks and outputs are kept (one per deck)")
    ap.add_argument("--rigid", type=int, help="rigid-body modes to drop (default: detected)")
    ap.add_argument("--write", help="only write the ccx deck of the (single) deck to this file")
    ap.add_argument("--ccx", default="ccx", help="ccx executable")
    ap.add_argument("--rbe2-rotations-free", action="store_true",
                    help="write RBE2 CM=123456 as ccx rigid bodies (rotations of the dependent grids free)")
    args = ap.parse_args(argv)
    if args.write:
        if len(args.decks) != 1:
            ap.error("--write takes one deck")
        d = convert(args.decks[0], element=args.element, n_modes=args.modes + 6,
                    rbe2_rotations="free" if args.rbe2_rotations_free else "refuse")
        with open(args.write, "w") as fh:
            fh.write(d.text)
        print(f"wrote {args.write}: {d.n_nodes} nodes, elements {d.elements}")
        for n in d.notes:
            print(f"note: {n}")
        return 0
    if shutil.which(args.ccx) is None:
        print(f"{args.ccx} is not on PATH (apt-get install -y calculix-ccx)")
        return 2
    status = 0
    for p in args.decks:
        wd = None if args.keep is None else os.path.join(args.keep, os.path.splitext(os.path.basename(p))[0])
        try:
            cmp = compare(p, n_modes=args.modes, element=args.element, mass=None if args.mass == "deck" else args.mass,
                          workdir=wd, ccx=args.ccx, n_rigid=args.rigid,
                          rbe2_rotations="free" if args.rbe2_rotations_free else "refuse")
        except (NotConvertible, InputError) as exc:
            print(f"{p}: {exc}")
            status = 1
            continue
        print(table(cmp, f"{p}: recalage vs ccx {args.element}"))
    return status


if __name__ == "__main__":
    raise SystemExit(main())
