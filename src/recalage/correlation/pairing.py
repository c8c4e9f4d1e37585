"""Pairing of test and model modes: by MAC, frequency as tie-break, each model mode used once."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..errors import InputError, check_array
from .mac import delta_f_percent
from ..text import text_table

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Pairing:
    """Test modes paired with model modes.

    Attributes
    ----------
    test_index : ndarray of int, shape (n_pairs,)
        Test mode (0-based column of the test shapes) of each pair, ascending.
    model_index : ndarray of int, shape (n_pairs,)
        Model mode paired with it (0-based), each used at most once.
    f_test, f_model : ndarray, shape (n_pairs,)
        Frequencies of the paired modes [Hz].
    delta_f : ndarray, shape (n_pairs,)
        ``100 (f_model - f_test) / f_test`` [%].
    mac : ndarray, shape (n_pairs,)
        MAC of each pair.
    n_test, n_model : int
        Numbers of test and model modes that were candidates.
    test_labels : ndarray of str, shape (n_test,), optional
        Names of the test modes (default ``"1"``, ``"2"``, ...).
    min_mac : float
        Pairs below this MAC were refused.
    """

    test_index: np.ndarray
    model_index: np.ndarray
    f_test: np.ndarray
    f_model: np.ndarray
    delta_f: np.ndarray
    mac: np.ndarray
    n_test: int
    n_model: int
    test_labels: np.ndarray | None = None
    min_mac: float = 0.0

    def __post_init__(self):
        ti = check_array("test_index", self.test_index, (None,), "iu").astype(np.int64)
        n = ti.shape[0]
        mi = check_array("model_index", self.model_index, (n,), "iu").astype(np.int64)
        arrays = {k: check_array(k, getattr(self, k), (n,), "fiu").astype(float)
                  for k in ("f_test", "f_model", "delta_f", "mac")}
        if n and (ti.min() < 0 or ti.max() >= self.n_test or mi.min() < 0 or mi.max() >= self.n_model):
            raise InputError("pairing: a test or model index is out of range")
        if np.unique(ti).size != n or np.unique(mi).size != n:
            raise InputError("pairing: a test or model mode appears in two pairs")
        if np.any(arrays["mac"] < 0) or np.any(arrays["mac"] > 1 + 1e-12):
            raise InputError("pairing: MAC values must lie in [0, 1]")
        labels = (np.array([str(j + 1) for j in range(self.n_test)]) if self.test_labels is None
                  else np.asarray(self.test_labels).astype(str))
        if labels.shape != (self.n_test,):
            raise InputError(f"array 'test_labels' has shape {labels.shape}, expected ({self.n_test},)")
        object.__setattr__(self, "test_index", ti)
        object.__setattr__(self, "model_index", mi)
        for k, v in arrays.items():
            object.__setattr__(self, k, v)
        object.__setattr__(self, "test_labels", labels)

    def __len__(self) -> int:
        return int(self.test_index.shape[0])

    @property
    def unpaired_test(self) -> np.ndarray:
        """Test modes left without a model partner (0-based), shape (n_unpaired,)."""
        return np.setdiff1d(np.arange(self.n_test), self.test_index)

    @property
    def unpaired_model(self) -> np.ndarray:
        """Model modes not used by any pair (0-based)."""
        return np.setdiff1d(np.arange(self.n_model), self.model_index)

    def model_of(self, test: int) -> int | None:
        """Model mode paired with test mode ``test`` (0-based), or None when it is unpaired."""
        hit = np.nonzero(self.test_index == int(test))[0]
        return int(self.model_index[hit[0]]) if hit.size else None

    def table(self) -> str:
        """Plain-text table: one row per test mode (unpaired ones marked), 1-based model modes."""
        rows = []
        for j in range(self.n_test):
            hit = np.nonzero(self.test_index == j)[0]
            if hit.size:
                p = hit[0]
                rows.append([self.test_labels[j], str(self.model_index[p] + 1), f"{self.f_test[p]:#.5g}",
                             f"{self.f_model[p]:#.5g}", f"{self.delta_f[p]:+.2f}", f"{self.mac[p]:.3f}"])
            else:
                rows.append([self.test_labels[j], "-", "", "", "", "unpaired"])
        return text_table(["test", "model", "f_test [Hz]", "f_model [Hz]", "df [%]", "MAC"], rows)

    def to_dict(self) -> dict:
        """JSON-ready form: one entry per pair (0-based indices) and the unpaired test modes."""
        return {
            "pairs": [
                {"test": int(t), "test_label": str(self.test_labels[t]), "model": int(m),
                 "f_test_hz": float(ft), "f_model_hz": float(fm), "delta_f_percent": float(df), "mac": float(c)}
                for t, m, ft, fm, df, c in zip(self.test_index, self.model_index, self.f_test, self.f_model,
                                               self.delta_f, self.mac)
            ],
            "unpaired_test": [int(j) for j in self.unpaired_test],
            "min_mac": float(self.min_mac),
        }


def pair_modes(mac, f_test, f_model, *, min_mac: float = 0.0, frequency_weight: float = 1e-3,
               test_labels=None) -> Pairing:
    """Pair test modes with model modes, each model mode at most once.

    The assignment (Hungarian algorithm, :func:`scipy.optimize.linear_sum_assignment`) maximises
    the total MAC of the pairs; the frequency deviation only breaks ties: the cost of a pair is
    ``-MAC + frequency_weight * min(|Delta f| / 100, 1)``, so two candidates whose MAC differs by
    less than ``frequency_weight`` are told apart by frequency.

    Parameters
    ----------
    mac : array_like, shape (n_test, n_model)
        MAC matrix, test shapes against model shapes (:func:`mac_matrix`).
    f_test : array_like, shape (n_test,)
        Test frequencies [Hz], positive.
    f_model : array_like, shape (n_model,)
        Model frequencies [Hz].
    min_mac : float
        Refuse pairs whose MAC is below this (the test mode is then reported unpaired).
    frequency_weight : float
        Weight of the relative frequency deviation in the cost (>= 0; small, a tie-break).
    test_labels : array_like of str, shape (n_test,), optional

    Returns
    -------
    Pairing
        Pairs sorted by test mode. With more test than model modes, or with ``min_mac``,
        some test modes stay unpaired.
    """
    ft = check_array("f_test", np.atleast_1d(f_test), (None,), "fiu").astype(float)
    fm = check_array("f_model", np.atleast_1d(f_model), (None,), "fiu").astype(float)
    c = check_array("mac", mac, (ft.shape[0], fm.shape[0]), "fiu").astype(float)
    if np.any(c < -1e-12) or np.any(c > 1 + 1e-12):
        raise InputError("array 'mac' has values outside [0, 1]")
    if not 0.0 <= min_mac <= 1.0:
        raise InputError(f"min_mac must lie in [0, 1], not {min_mac}")
    if frequency_weight < 0:
        raise InputError(f"frequency_weight must be non-negative, not {frequency_weight}")
    n_test, n_model = c.shape
    if n_test == 0 or n_model == 0:
        raise InputError(f"nothing to pair: {n_test} test and {n_model} model modes")
    df = delta_f_percent(fm[None, :], ft[:, None])
    cost = -c + frequency_weight * np.minimum(np.abs(df) / 100.0, 1.0)
    allowed = c >= min_mac
    # a refused pair costs the same as staying unpaired (0); allowed pairs cost less when
    # min_mac > frequency_weight, so the assignment never prefers a refused one
    cost = np.where(allowed, cost, 0.0)
    rows, cols = linear_sum_assignment(cost)
    keep = allowed[rows, cols]
    rows, cols = rows[keep], cols[keep]
    order = np.argsort(rows)
    rows, cols = rows[order], cols[order]
    if rows.size < n_test:
        log.info("pairing: %d of %d test modes unpaired (min_mac=%g)", n_test - rows.size, n_test, min_mac)
    return Pairing(rows, cols, ft[rows], fm[cols], df[rows, cols], c[rows, cols], n_test, n_model,
                   test_labels, float(min_mac))
