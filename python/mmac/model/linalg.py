"""Companion matrices, the Hurwitz test and the Lyapunov equation, in NumPy.

The parameter vector is the **last row** of the companion matrix (docs/conventions.md), so the
characteristic polynomial of ``companion(theta)`` is ``s^n - theta_n s^(n-1) - ... - theta_1``.
The Rust core has its own implementation (``rust/linalg/companion.rs``); tests compare the two.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
import numpy.typing as npt

__all__ = ["companion", "is_hurwitz", "solve_lyapunov"]


def companion(theta: npt.ArrayLike) -> np.ndarray:
    """The (n, n) companion matrix whose last row is ``theta``."""
    row = np.asarray(theta, dtype=float)
    a = np.eye(row.size, k=1)
    a[-1, :] = row
    return a


def is_hurwitz(theta: npt.ArrayLike) -> bool:
    """Whether all eigenvalues of ``companion(theta)`` have negative real part.

    Decided exactly on the characteristic polynomial ``s^n - theta_n s^(n-1) - ... - theta_1``
    by the Routh array, the same test as the Rust core (``rust/linalg/companion.rs``), so both accept
    the same reference models even at the margin, where eigenvalues computed in floating point
    would be ambiguous.
    """
    row = np.asarray(theta, dtype=float).ravel()
    coefficients = [1.0] + [-c for c in row[::-1]]
    if row.size == 0 or any(not np.isfinite(c) or c <= 0.0 for c in coefficients):
        return False
    upper = coefficients[0::2]
    lower = coefficients[1::2]
    # Extreme coefficients overflow to inf/NaN exactly as the core's f64 arithmetic does; the
    # verdict follows the same comparisons, so the overflow is expected, not worth a warning.
    with np.errstate(over="ignore", invalid="ignore"):
        while lower:
            if lower[0] <= 0.0:
                return False
            below = [*lower, 0.0]
            upper, lower = (
                lower,
                [upper[j + 1] - upper[0] / lower[0] * below[j + 1] for j in range(len(upper) - 1)],
            )
    return True


def solve_lyapunov(a: np.ndarray, q: Optional[np.ndarray] = None) -> np.ndarray:
    """P solving ``a.T @ P + P @ a = -q`` (q defaults to the identity), by the Kronecker form.

    Parameters
    ----------
    a : ndarray, shape (n, n)
        A Hurwitz matrix.
    q : ndarray, shape (n, n), optional
        Symmetric positive definite.

    Returns
    -------
    ndarray, shape (n, n)
        The symmetric positive definite solution.
    """
    n = a.shape[0]
    q = np.eye(n) if q is None else np.asarray(q, dtype=float)
    identity = np.eye(n)
    # vec(A^T P + P A) = (I kron A^T + A^T kron I) vec(P) with column-major vec.
    operator = np.kron(identity, a.T) + np.kron(a.T, identity)
    p = np.linalg.solve(operator, -q.reshape(-1, order="F")).reshape(n, n, order="F")
    symmetric: np.ndarray = 0.5 * (p + p.T)
    return symmetric
