"""Where to put the identification models: convex hulls, barycentric coordinates, simplices
around an uncertainty box, random hulls.

Second level adaptation needs theta_p inside the convex hull of the models' parameters
theta_1..theta_N (shape (N, n)); its true weights are the barycentric coordinates alpha*
with ``sum_i alpha*_i theta_i = theta_p`` and ``sum_i alpha*_i = 1``.

>>> import numpy as np
>>> from mmac import placement
>>> models = placement.simplex_around_box([-1.0, -1.0], [1.0, 1.0])
>>> models.shape
(3, 2)
>>> bool(placement.contains(models, [0.9, 0.9]))
True
>>> np.round(placement.barycentric(models, [0.0, 0.0]), 3)
array([0.5 , 0.25, 0.25])

For input-output banks (:class:`mmac.OutputSecondLevel`) the same is stated in coefficient
space: a transfer function ``k_p Z_p / R_p`` (m + 1 numerator and n + 1 monic denominator
coefficients, highest power first) is the point ``c = [numerator; denominator[1:]]`` of
dimension n + m + 1, independent of the filter Lambda (theta_i is affine in c_i).

>>> bank = placement.coefficient_simplex([1.5, 5.0, -1.5, 1.5], [2.5, 7.0, 1.5, 2.5], m=1)
>>> len(bank), bank[0]
(5, ((1.4, 4.8), (1.0, -1.8, 1.4)))
>>> weights = placement.coefficient_alpha_star(bank, ([2.0, 6.0], [1.0, -1.0, 2.0]))
>>> bool(weights.min() > 0.0), round(float(weights.sum()), 12)
(True, 1.0)
"""

from __future__ import annotations

import itertools
from typing import Any, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from ._validate import fail, matrix, vector

__all__ = [
    "barycentric",
    "contains",
    "simplex_around_box",
    "box_vertices",
    "random_hull",
    "affinely_independent",
    "coefficient_vector",
    "transfer_function",
    "coefficient_simplex",
    "coefficient_alpha_star",
]

#: A transfer function as (numerator, denominator), coefficients highest power first.
TransferFunction = Tuple[Tuple[float, ...], Tuple[float, ...]]


def _augmented(models: npt.ArrayLike, theta: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``[d_1 .. d_N; 1 .. 1]`` (n+1, N) and ``[d; 1]`` (n+1,) in centred, scaled coordinates
    ``d = (theta - c) / s`` (c the models' centroid, s their spread). Barycentric coordinates
    are affine invariant, and this keeps the systems well conditioned for a small bank far
    from the origin."""
    m = np.array(matrix(models, "models", None, None))
    t = np.array(vector(theta, "theta", m.shape[1]))
    center = m.mean(axis=0)
    # Whiten the centred models along their principal axes, so that a thin hull is as well
    # conditioned as a round one; directions without spread keep their raw scale.
    _, widths, axes = np.linalg.svd(m - center, full_matrices=False)
    scale = np.where(widths > 1e-12 * max(widths.max(initial=0.0), 1e-300), widths, 1.0)
    scale = scale / np.sqrt(m.shape[0])

    def project(points: np.ndarray) -> np.ndarray:
        projected: np.ndarray = ((points - center) @ axes.T) / scale
        return projected

    residual = (t - center) - ((t - center) @ axes.T) @ axes  # the part outside the models' span
    d, dt = project(m), project(t)
    if residual.size and np.linalg.norm(residual) > 0.0:
        d = np.hstack([d, np.zeros((m.shape[0], 1))])
        dt = np.append(dt, np.linalg.norm(residual) / max(float(np.abs(m - center).max()), 1e-300))
    return np.vstack([d.T, np.ones(m.shape[0])]), np.append(dt, 1.0)


def barycentric(models: npt.ArrayLike, theta: npt.ArrayLike) -> np.ndarray:
    """The weights alpha with ``sum_i alpha_i theta_i = theta`` and ``sum_i alpha_i = 1``.

    Parameters
    ----------
    models : array_like, shape (N, n)
    theta : array_like, shape (n,)

    Returns
    -------
    ndarray, shape (N,)
        Unique for N = n + 1 affinely independent models. For N > n + 1 the weights are not
        unique (any of them gives the same ``sum_i alpha_i theta_i``) and the minimum-norm
        solution is returned; for N < n + 1 the least-squares fit.
    """
    system, rhs = _augmented(models, theta)
    alpha, *_ = np.linalg.lstsq(system, rhs, rcond=None)
    result: np.ndarray = alpha
    return result


def _nonnegative_least_squares(a: np.ndarray, b: np.ndarray, max_iterations: int = 500) -> np.ndarray:
    """Lawson-Hanson active-set NNLS: argmin |a x - b| subject to x >= 0."""
    n = a.shape[1]
    x = np.zeros(n)
    passive = np.zeros(n, dtype=bool)
    tolerance = 1e-12 * max(1.0, float(np.abs(a).max())) * n
    for _ in range(max_iterations):
        gradient = a.T @ (b - a @ x)
        candidates = ~passive & (gradient > tolerance)
        if not candidates.any():
            break
        passive[np.argmax(np.where(candidates, gradient, -np.inf))] = True
        while True:
            z = np.zeros(n)
            z[passive], *_ = np.linalg.lstsq(a[:, passive], b, rcond=None)
            if np.all(z[passive] > 0.0):
                x = z
                break
            blocking = passive & (z <= 0.0)
            step = np.min(x[blocking] / (x[blocking] - z[blocking]))
            x = x + step * (z - x)
            passive &= x > tolerance
    return x


def contains(models: npt.ArrayLike, theta: npt.ArrayLike, tolerance: float = 1e-9) -> bool:
    """Whether theta lies in the convex hull of the models (boundary included).

    Decided by non-negative least squares on ``[theta_i; 1] alpha = [theta; 1]``: theta is in
    the hull when a non-negative alpha reproduces it to ``tolerance`` relative to the models'
    spread (the distance of the farthest model from their centroid).

    Parameters
    ----------
    models : array_like, shape (N, n)
    theta : array_like, shape (n,)
    tolerance : float
    """
    system, rhs = _augmented(models, theta)
    alpha = _nonnegative_least_squares(system, rhs)
    return bool(np.linalg.norm(system @ alpha - rhs) <= tolerance)


def affinely_independent(models: npt.ArrayLike) -> bool:
    """Whether the N models span an (N-1)-dimensional simplex: no model is an affine
    combination of the others, i.e. the differences ``theta_i - theta_N`` have rank N - 1.

    The rank is judged relative to the size of the differences (not of the models), so a small
    simplex far from the origin is not mistaken for a degenerate one.
    """
    m = np.array(matrix(models, "models", None, None))
    differences = m[:-1] - m[-1]
    if differences.size == 0:
        return True
    singular = np.linalg.svd(differences, compute_uv=False)
    tolerance = max(differences.shape) * np.finfo(float).eps * singular.max()
    return bool(singular.max() > 0.0 and np.sum(singular > tolerance) == m.shape[0] - 1)


def _box(lower: npt.ArrayLike, upper: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    low = np.array(vector(lower, "lower"))
    high = np.array(vector(upper, "upper", low.size))
    if np.any(high < low):
        k = int(np.argmax(high < low))
        raise fail(f"upper[{k}]", f"expected upper >= lower, got {high[k]} < {low[k]}")
    return low, high


def simplex_around_box(lower: npt.ArrayLike, upper: npt.ArrayLike, margin: float = 0.0) -> np.ndarray:
    """n + 1 vertices of a simplex whose hull contains the box ``lower <= theta <= upper``.

    The corner simplex ``{theta >= lower', sum_j (theta_j - lower'_j) / w_j <= n}`` with
    ``w = upper' - lower'``: its vertices are ``lower'`` and ``lower' + n w_j e_j``, and the box's
    far corner lies on its face. ``margin`` (a fraction of the box width) enlarges the box
    ``lower' = lower - margin w``, ``upper' = upper + margin w`` first, so the box is strictly
    inside.

    Returns
    -------
    ndarray, shape (n + 1, n)
    """
    low, high = _box(lower, upper)
    if margin < 0.0:
        raise fail("margin", f"expected a non-negative margin, got {margin}")
    width = high - low
    width = np.where(width > 0.0, width, 1.0)  # a flat direction still needs a simplex
    low = low - margin * width
    width = width * (1.0 + 2.0 * margin)
    n = low.size
    return np.vstack([low, low + n * np.diag(width)])


def box_vertices(lower: npt.ArrayLike, upper: npt.ArrayLike) -> np.ndarray:
    """The 2^n corners of the box ``lower <= theta <= upper``, shape (2^n, n)."""
    low, high = _box(lower, upper)
    return np.array(list(itertools.product(*zip(low, high))), dtype=float)


def random_hull(
    theta: npt.ArrayLike,
    n_models: int,
    rng: Optional[np.random.Generator] = None,
    spread: float = 1.0,
) -> np.ndarray:
    """``n_models`` random models whose convex hull contains theta strictly inside.

    Draws positive weights w (summing to one) and offsets d_i ~ N(0, spread^2), then moves the
    last model so that ``sum_i w_i d_i = 0``: theta is the w-weighted mean of the models.

    Parameters
    ----------
    theta : array_like, shape (n,)
    n_models : int
        N >= 2 (N >= n + 1 for a hull with interior).
    rng : numpy.random.Generator, optional
    spread : float
        Scale of the offsets.

    Returns
    -------
    ndarray, shape (N, n)
    """
    center = np.array(vector(theta, "theta"))
    if isinstance(n_models, bool) or not isinstance(n_models, (int, np.integer)) or n_models < 2:
        raise fail("n_models", f"expected an integer >= 2, got {n_models!r}")
    rng = np.random.default_rng() if rng is None else rng
    weights = rng.uniform(0.2, 1.0, n_models)
    weights /= weights.sum()
    offsets = rng.normal(0.0, spread, (n_models, center.size))
    offsets[-1] = -(weights[:-1] @ offsets[:-1]) / weights[-1]
    models: np.ndarray = center + offsets
    return models


# --------------------------------------------------------------------------- coefficient space


def _pair(value: Any, field: str) -> Tuple[np.ndarray, np.ndarray]:
    """(numerator, denominator) of a pair or of a constant :class:`mmac.TransferFunctionPlant`."""
    if hasattr(value, "coefficients_at") and hasattr(value, "is_time_varying"):
        if value.is_time_varying:
            raise fail(field, "expected constant coefficients, got a time-varying plant")
        numerator, denominator = value.coefficients_at(0.0)
        return np.asarray(numerator, dtype=float), np.asarray(denominator, dtype=float)
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise fail(field, f"expected a (numerator, denominator) pair, got {value!r}")
    numerator = np.array(vector(value[0], f"{field}.numerator"))
    denominator = np.array(vector(value[1], f"{field}.denominator"))
    if denominator.size < 2 or denominator[0] != 1.0:
        raise fail(
            f"{field}.denominator", f"expected a monic polynomial of degree >= 1, got {denominator.tolist()}"
        )
    if numerator.size >= denominator.size:
        raise fail(f"{field}.numerator", "expected a degree below the denominator's")
    return numerator, denominator


def coefficient_vector(numerator: npt.ArrayLike, denominator: npt.ArrayLike) -> np.ndarray:
    """``c = [numerator; denominator[1:]]``, shape (n + m + 1,): a transfer function's point in
    coefficient space (highest power first; the monic denominator's leading 1 dropped)."""
    num, den = _pair((numerator, denominator), "transfer_function")
    return np.concatenate([num, den[1:]])


def transfer_function(coefficients: npt.ArrayLike, m: int) -> TransferFunction:
    """The inverse of :func:`coefficient_vector`: (numerator (m + 1), denominator (n + 1)) of
    ``c`` (shape (n + m + 1,)) for a numerator of degree ``m``."""
    c = np.array(vector(coefficients, "coefficients"))
    if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or not 0 <= m < (c.size - 1) / 2:
        raise fail("m", f"expected a numerator degree 0 <= m < n for {c.size} coefficients, got {m!r}")
    return tuple(c[: m + 1].tolist()), (1.0, *c[m + 1 :].tolist())


def coefficient_simplex(
    lower: npt.ArrayLike, upper: npt.ArrayLike, m: int, margin: float = 0.1
) -> Tuple[TransferFunction, ...]:
    """The N = n + m + 2 transfer functions at the vertices of :func:`simplex_around_box` around
    the box ``lower <= c <= upper`` of coefficient vectors ``c = [numerator (m + 1);
    denominator[1:] (n)]`` (shape (n + m + 1,) each): a fixed bank whose hull contains every
    plant of the box. Keep the box on one side of ``k_p = 0`` (``lower[0] > 0`` or ``upper[0]
    < 0``) with the margin, or the bank's gains disagree in sign."""
    vertices = simplex_around_box(lower, upper, margin=margin)
    return tuple(transfer_function(v, m) for v in vertices)


def coefficient_alpha_star(models: Sequence[Any], plant: Any) -> np.ndarray:
    """The true weights alpha* of a constant plant over a bank of transfer functions: the
    barycentric coordinates of its coefficient vector among the models' (``sum_i alpha*_i c_i
    = c_p``, ``sum_i alpha*_i = 1``), which ``OutputSecondLevel``'s alpha converges to.

    Parameters
    ----------
    models : sequence of (numerator, denominator)
        N transfer functions of the plant's degrees (an ``OutputSecondLevel``'s ``models``).
    plant : (numerator, denominator) or TransferFunctionPlant

    Returns
    -------
    ndarray, shape (N,)
        Unique for N = n + m + 2 affinely independent models (minimum norm for more).
    """
    num, den = _pair(plant, "plant")
    point = np.concatenate([num, den[1:]])
    bank = []
    for i, model in enumerate(models):
        model_num, model_den = _pair(model, f"models[{i}]")
        if (model_num.size, model_den.size) != (num.size, den.size):
            raise fail(f"models[{i}]", f"expected the plant's degrees ({num.size - 1}, {den.size - 1})")
        bank.append(np.concatenate([model_num, model_den[1:]]))
    if not bank:
        raise fail("models", "expected at least one model")
    return barycentric(np.array(bank), point)
