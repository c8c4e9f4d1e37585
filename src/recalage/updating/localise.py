"""Localisation of modelling errors (paper eq. 17): parts whose CRE share is >= delta x max."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..cre.problem import CREResult
from ..errors import InputError


@dataclass(frozen=True)
class Localisation:
    """Substructures (or elements) selected by xi_E^2 >= delta max_E xi_E^2.

    Attributes
    ----------
    labels : tuple of str
        All candidates (substructure names or element ids as strings).
    contributions : ndarray, shape (n,)
        Weighted contributions xi_ET^2 (units of xi_r^2).
    selected : tuple of str
        Labels that pass the criterion (and the user's include/exclude), largest first.
    delta : float
    level : str
        "substructure" or "element".
    """

    labels: tuple
    contributions: np.ndarray
    selected: tuple
    delta: float
    level: str

    def ranking(self) -> list[tuple[str, float]]:
        """(label, contribution) sorted by decreasing contribution."""
        order = np.argsort(-self.contributions)
        return [(self.labels[i], float(self.contributions[i])) for i in order]

    def to_dict(self) -> dict:
        return {l: float(c) for l, c in zip(self.labels, self.contributions)}


def localise(result: CREResult, *, delta: float = 0.8, level: str = "substructure", include=None,
             exclude=None) -> Localisation:
    """Select the most erroneous parts.

    Parameters
    ----------
    result : CREResult
    delta : float
        Threshold relative to the largest contribution, 0 < delta <= 1 (paper: 0.8).
    level : {"substructure", "element"}
    include : sequence of str, optional
        Always selected (the user extends the selection).
    exclude : sequence of str, optional
        Never selected, and ignored for the maximum (the user restricts the selection).
    """
    if not 0 < delta <= 1:
        raise InputError(f"setting 'delta' must be in (0, 1], got {delta}")
    if level == "substructure":
        labels = tuple(result.substructures)
        contrib = np.asarray(result.substructure_T, float)
    elif level == "element":
        if result.element.size == 0:
            raise InputError("element-level localisation needs a model with element matrices")
        labels = tuple(str(i) for i in result.element_ids)
        contrib = np.asarray(result.element_T, float)
    else:
        raise InputError(f"level must be 'substructure' or 'element', not {level!r}")
    for name, group in (("include", include), ("exclude", exclude)):
        for l in group or ():
            if l not in labels:
                raise InputError(f"{name}: unknown {level} '{l}'")
    excl = set(exclude or ())
    cand = np.array([l not in excl for l in labels])
    cmax = contrib[cand].max() if cand.any() else 0.0
    sel = [i for i in np.argsort(-contrib) if cand[i] and contrib[i] >= delta * cmax and cmax > 0]
    chosen = [labels[i] for i in sel]
    for l in include or ():
        if l not in chosen:
            chosen.append(l)
    return Localisation(labels, contrib, tuple(chosen), float(delta), level)
