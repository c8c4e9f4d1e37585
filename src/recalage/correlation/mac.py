"""Modal assurance criterion (MAC) between sets of shapes, and frequency deviations.

The MAC of two shapes ``a`` and ``b`` observed at the same ``m`` channels is

    MAC(a, b) = |a^H W b|^2 / ((a^H W a) (b^H W b)),

with ``W`` the identity unless a channel weighting is given. It lies in [0, 1], equals 1 for
collinear shapes and does not depend on the scale, the sign or the complex phase of either shape.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError, check_array


def _shapes(name: str, a, m: int | None = None) -> np.ndarray:
    """Shapes as a 2D float or complex array (m, n); a vector is one shape."""
    arr = np.asarray(a)
    if arr.ndim == 1:
        arr = arr[:, None]
    arr = check_array(name, arr, (m, None), "fciu")
    if arr.shape[0] == 0:
        raise InputError(f"array '{name}' has no channel (shape {arr.shape})")
    return arr.astype(complex if np.iscomplexobj(arr) else float)


def _weight(weight, m: int) -> np.ndarray | None:
    """A channel weighting as None, a vector (m,) or a Hermitian matrix (m, m)."""
    if weight is None:
        return None
    w = np.asarray(weight)
    if w.ndim == 1:
        w = check_array("weight", w, (m,), "fiu").astype(float)
        if np.any(w < 0):
            raise InputError(f"array 'weight' has a negative entry at index {int(np.argmin(w))}")
        return w
    w = check_array("weight", w, (m, m), "fciu")
    if not np.allclose(w, w.conj().T, rtol=1e-10, atol=1e-12 * np.abs(w).max()):
        raise InputError("array 'weight' must be a Hermitian (symmetric) matrix")
    return w


def _apply(weight: np.ndarray | None, b: np.ndarray) -> np.ndarray:
    if weight is None:
        return b
    if weight.ndim == 1:
        return weight[:, None] * b
    return weight @ b


def _normalised(name: str, a: np.ndarray, weight: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Columns scaled to a largest entry of 1 (no under/overflow) and their squared norms.

    Returns the scaled shapes, shape (m, n), and ``a_j^H W a_j``, shape (n,); a shape that is
    zero at the channels (or has a zero weighted norm) raises InputError.
    """
    peak = np.max(np.abs(a), axis=0)
    zero = ~(peak > 0)
    if np.any(zero):
        raise InputError(f"array '{name}': shape {int(np.argmax(zero))} (column) is zero at every channel; "
                         "its MAC is undefined")
    a = a / peak[None, :]
    n2 = np.real(np.einsum("ij,ij->j", a.conj(), _apply(weight, a)))
    bad = ~(n2 > 1e-14 * (1.0 if weight is None else np.abs(weight).max()))
    if np.any(bad):
        raise InputError(f"array '{name}': shape {int(np.argmax(bad))} (column) has a zero weighted norm; "
                         "its MAC is undefined")
    return a, n2


def mac_matrix(a, b, *, weight=None) -> np.ndarray:
    """MAC between every shape of ``a`` and every shape of ``b``.

    Parameters
    ----------
    a : array_like, shape (m, n_a) or (m,), real or complex
        First set of shapes (e.g. test shapes) at ``m`` channels.
    b : array_like, shape (m, n_b) or (m,), real or complex
        Second set of shapes (e.g. model shapes observed at the same channels).
    weight : array_like, shape (m,) or (m, m), optional
        Channel weighting ``W`` (a diagonal, or a Hermitian positive semi-definite matrix such
        as a reduced mass for a mass-weighted MAC). Default: identity.

    Returns
    -------
    ndarray, shape (n_a, n_b)
        ``MAC[i, j] = |a_i^H W b_j|^2 / ((a_i^H W a_i)(b_j^H W b_j))``, in [0, 1].

    Raises
    ------
    InputError
        Different numbers of channels, non-finite values, or a shape that is zero at the channels.
    """
    a = _shapes("a", a)
    b = _shapes("b", b)
    if a.shape[0] != b.shape[0]:
        raise InputError(f"arrays 'a' and 'b' have {a.shape[0]} and {b.shape[0]} channels (rows); "
                         "shapes must be observed at the same channels")
    w = _weight(weight, a.shape[0])
    a, na = _normalised("a", a, w)
    b, nb = _normalised("b", b, w)
    cross = a.conj().T @ _apply(w, b)
    mac = np.abs(cross) ** 2 / np.outer(na, nb)
    return np.clip(mac, 0.0, 1.0)


def auto_mac(a, *, weight=None) -> np.ndarray:
    """MAC of a set of shapes with itself (diagonal 1; off-diagonal shows spatial aliasing).

    Parameters
    ----------
    a : array_like, shape (m, n), real or complex
    weight : array_like, shape (m,) or (m, m), optional
        Channel weighting, as in :func:`mac_matrix`.

    Returns
    -------
    ndarray, shape (n, n)
        Symmetric, with ones on the diagonal.
    """
    out = mac_matrix(a, a, weight=weight)
    np.fill_diagonal(out, 1.0)
    return out


def delta_f_percent(f_model, f_test) -> np.ndarray:
    """Frequency deviation of the model from the test, in percent.

    Parameters
    ----------
    f_model, f_test : array_like, broadcastable shapes
        Model and test frequencies [Hz]; ``f_test`` must be positive.

    Returns
    -------
    ndarray
        ``100 (f_model - f_test) / f_test`` [%].
    """
    fm = np.asarray(f_model, dtype=float)
    ft = np.asarray(f_test, dtype=float)
    if np.any(~np.isfinite(ft)) or np.any(ft <= 0):
        raise InputError("test frequencies must be finite and positive to compute Delta f")
    return 100.0 * (fm - ft) / ft
