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
    candidates : tuple of str
        Labels the selection was made among: the parts that own a free parameter (empty: all).
        The others (a mass matrix given whole, a fixed part) cannot be corrected; their share of
        the error is :attr:`uncorrectable_share`, reported, never selected.
    """

    labels: tuple
    contributions: np.ndarray
    selected: tuple
    delta: float
    level: str
    candidates: tuple = ()

    @property
    def uncorrectable(self) -> dict:
        """{label: share of the total contribution} for the parts that are not candidates, largest first."""
        if not self.candidates:
            return {}
        tot = float(np.sum(self.contributions))
        cand = set(self.candidates)
        out = {l: (float(c) / tot if tot > 0 else 0.0) for l, c in zip(self.labels, self.contributions)
               if l not in cand}
        return dict(sorted(out.items(), key=lambda kv: -kv[1]))

    @property
    def uncorrectable_share(self) -> float:
        """Fraction of the error (sum of the contributions) in parts with no free parameter."""
        return float(sum(self.uncorrectable.values()))

    def widened(self, delta: float, *, at_least_one_more: bool = True) -> tuple:
        """The candidates whose contribution is >= delta x the largest candidate's, largest first,
        joined to :attr:`selected`; with ``at_least_one_more``, the next candidate of the ranking is
        added when the lower threshold brings in nothing new. Shape: tuple of labels."""
        cand = set(self.candidates or self.labels)
        ranked = [(l, c) for l, c in self.ranking() if l in cand]
        if not ranked:
            return tuple(self.selected)
        cmax = ranked[0][1]
        chosen = list(self.selected)
        for l, c in ranked:
            if cmax > 0 and c >= delta * cmax and l not in chosen:
                chosen.append(l)
        if at_least_one_more and len(chosen) == len(self.selected):
            for l, _ in ranked:
                if l not in chosen:
                    chosen.append(l)
                    break
        return tuple(chosen)

    def describe(self, top: int = 3) -> str:
        """One line: the largest candidate contributions (share of the total) and the uncorrectable share."""
        tot = float(np.sum(self.contributions))
        cand = set(self.candidates or self.labels)
        ranked = [(l, c) for l, c in self.ranking() if l in cand][:top]
        txt = ", ".join(f"{l} {100 * c / tot:.0f} %" for l, c in ranked) if tot > 0 else "no error"
        unc = self.uncorrectable
        if unc:
            big = ", ".join(f"{l} {100 * v:.0f} %" for l, v in list(unc.items())[:3])
            txt += f"; error in parts with no free parameter: {100 * self.uncorrectable_share:.0f} % ({big})"
        return txt

    def ranking(self) -> list[tuple[str, float]]:
        """(label, contribution) sorted by decreasing contribution."""
        order = np.argsort(-self.contributions)
        return [(self.labels[i], float(self.contributions[i])) for i in order]

    def to_dict(self) -> dict:
        return {l: float(c) for l, c in zip(self.labels, self.contributions)}


def localise(result: CREResult, *, delta: float = 0.8, level: str = "substructure", include=None,
             exclude=None, candidates=None) -> Localisation:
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
    candidates : sequence of str, optional
        Only these may be selected, and the maximum is taken over them (the parts that own a free
        parameter, :func:`correctable_parts`); the others' share of the error is reported
        (:attr:`Localisation.uncorrectable_share`). Default: every part.
    """
    if not 0 < delta <= 1:
        raise InputError(f"setting 'delta' must be in (0, 1], got {delta}")
    if level == "substructure":
        labels = tuple(result.substructure_names)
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
    allowed = None if candidates is None else set(candidates)
    if allowed is not None:
        unknown = [l for l in allowed if l not in labels]
        if unknown:
            raise InputError(f"candidates: unknown {level} '{unknown[0]}'")
    cand = np.array([l not in excl and (allowed is None or l in allowed) for l in labels])
    cmax = contrib[cand].max() if cand.any() else 0.0
    sel = [i for i in np.argsort(-contrib) if cand[i] and contrib[i] >= delta * cmax and cmax > 0]
    chosen = [labels[i] for i in sel]
    for l in include or ():
        if l not in chosen:
            chosen.append(l)
    cands = () if allowed is None else tuple(l for l in labels if l in allowed and l not in excl)
    return Localisation(labels, contrib, tuple(chosen), float(delta), level, cands)


def correctable_parts(model, parameters=None, exclude=()) -> tuple:
    """Substructures that own at least one free parameter (``parameters``: the names allowed to
    move, default all), in the model's order, without ``exclude``."""
    allowed = None if parameters is None else set(parameters)
    owners = {p.substructure for p in model.parameters if allowed is None or p.name in allowed}
    return tuple(s for s in model.substructures if s in owners and s not in set(exclude or ()))
