"""Section constants of Nastran's PBARL / PBEAML shapes (Nastran's DIMi conventions).

Axes as in the Nastran quick reference: y (plane 1) is the section's vertical, z (plane 2) its
horizontal; ``I1`` = integral of y^2 (resists bending in the element x-y plane), ``I2`` = integral
of z^2. Formulas are the textbook ones:

- ROD (DIM1 = r), TUBE (DIM1 = outer r, DIM2 = inner r), TUBE2 (DIM1 = outer r, DIM2 = wall t):
  exact, J = I1 + I2.
- BAR (DIM1 = width along z, DIM2 = height along y): J = a b^3 (1/3 - 0.21 (b/a)(1 - b^4/(12 a^4))),
  a >= b the sides (Roark, as Nastran).
- BOX (DIM1 = width, DIM2 = height, DIM3 = horizontal walls, DIM4 = vertical walls): Bredt's
  thin-walled J = 2 t3 t4 (b - t4)^2 (h - t3)^2 / (b t4 + h t3 - t4^2 - t3^2).
- I (DIM1 = height, DIM2 = bottom flange width, DIM3 = top flange width, DIM4 = web, DIM5 = bottom
  flange, DIM6 = top flange): I1 about the centroid, J = (a ta^3 + b tb^3 + hf tw^3) / 3 (open
  thin-walled, hf = distance between flange mid-planes).

Other shapes raise :class:`~recalage.errors.InputError`; a PBAR/PBEAM with explicit constants works
for any section.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError

SHAPES = ("ROD", "TUBE", "TUBE2", "BAR", "BOX", "I")
N_DIM = {"ROD": 1, "TUBE": 2, "TUBE2": 2, "BAR": 2, "BOX": 4, "I": 6}


@dataclass(frozen=True)
class Section:
    """Constants of a beam section [m^2, m^4]."""

    A: float
    I1: float
    I2: float
    J: float


def section(shape: str, dims, *, where: str = "") -> Section:
    """Constants of a Nastran library section.

    Parameters
    ----------
    shape : str
        Nastran TYPE of the PBARL/PBEAML card (``"ROD"``, ``"TUBE"``, ``"TUBE2"``, ``"BAR"``,
        ``"BOX"``, ``"I"``).
    dims : sequence of float
        DIM1, DIM2, ... [m].
    where : str
        Card description for error messages (e.g. ``"PBARL 3"``).
    """
    shape = str(shape).strip().upper()
    if shape not in SHAPES:
        raise InputError(f"{where}: section shape '{shape}' is not supported (supported: {', '.join(SHAPES)}); "
                         "give the section constants on a PBAR or PBEAM card instead")
    d = [float(x) for x in dims]
    if len(d) < N_DIM[shape]:
        raise InputError(f"{where}: shape {shape} needs {N_DIM[shape]} dimensions, got {len(d)}")
    d = d[: N_DIM[shape]]
    if not all(math.isfinite(x) and x > 0 for x in d):
        raise InputError(f"{where}: section dimensions must be positive and finite, got {d}")
    if shape == "ROD":
        r = d[0]
        i = math.pi * r**4 / 4
        return Section(math.pi * r**2, i, i, 2 * i)
    if shape in ("TUBE", "TUBE2"):
        ro = d[0]
        ri = d[1] if shape == "TUBE" else d[0] - d[1]
        if not 0 <= ri < ro:
            raise InputError(f"{where}: TUBE inner radius must be in [0, outer radius)")
        i = math.pi * (ro**4 - ri**4) / 4
        return Section(math.pi * (ro**2 - ri**2), i, i, 2 * i)
    if shape == "BAR":
        b, h = d  # b along z, h along y
        a_, b_ = max(b, h), min(b, h)
        J = a_ * b_**3 * (1 / 3 - 0.21 * (b_ / a_) * (1 - b_**4 / (12 * a_**4)))
        return Section(b * h, b * h**3 / 12, h * b**3 / 12, J)
    if shape == "BOX":
        b, h, t3, t4 = d
        if not (b > 2 * t4 and h > 2 * t3):
            raise InputError(f"{where}: BOX walls are thicker than the box (need DIM1 > 2 DIM4, DIM2 > 2 DIM3)")
        bi, hi = b - 2 * t4, h - 2 * t3
        J = 2 * t3 * t4 * (b - t4) ** 2 * (h - t3) ** 2 / (b * t4 + h * t3 - t4**2 - t3**2)
        return Section(b * h - bi * hi, (b * h**3 - bi * hi**3) / 12, (h * b**3 - hi * bi**3) / 12, J)
    # I section
    h, a, b, tw, ta, tb = d
    hw = h - ta - tb
    if hw <= 0:
        raise InputError(f"{where}: I section flanges (DIM5 + DIM6) are thicker than its height DIM1")
    parts = [(a * ta, ta / 2, a, ta), (tw * hw, ta + hw / 2, tw, hw), (b * tb, h - tb / 2, b, tb)]  # (area, y, w, t)
    A = sum(p[0] for p in parts)
    yc = sum(p[0] * p[1] for p in parts) / A
    I1 = sum(w * t**3 / 12 + ar * (y - yc) ** 2 for ar, y, w, t in parts)
    I2 = (ta * a**3 + hw * tw**3 + tb * b**3) / 12
    hf = h - (ta + tb) / 2
    J = (a * ta**3 + b * tb**3 + hf * tw**3) / 3
    return Section(A, I1, I2, J)
