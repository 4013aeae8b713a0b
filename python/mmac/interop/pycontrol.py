"""python-control systems in, python-control time responses out (``pip install control``).

mmac's plants and reference models are companion forms ``x' = A(theta) x + e_n u`` with
theta the last row of ``A`` (see ``docs/conventions.md``). A controllable SISO
``StateSpace`` ``x' = A x + B u, y = C x + D u`` has exactly one such form, reached by the
state transformation ``x_c = T x`` with ``T = C_c C^-1`` (the controllability matrices of the
companion form and of the system): then ``T A T^-1 = A(theta)`` and ``T B = e_n``, and the
output is ``y = C T^-1 x_c + D u``. :func:`companion_form` returns theta, T and that output
map, so recorded plant states map back to the system's own coordinates and outputs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..model._validate import fail
from ..model.linalg import companion

if TYPE_CHECKING:  # pragma: no cover
    from ..model.scenario import Plant, ReferenceModel
    from ..result import Result

__all__ = ["CompanionForm", "companion_form", "poles_to_theta", "reference_from_control", "to_control"]


def require_control() -> Any:
    """The python-control package, or a clear error saying how to get it."""
    try:
        import control
    except ImportError:
        raise fail("sys", "python-control is needed: pip install control (or mmac[control])") from None
    return control


def _controllability(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``[b, A b, ..., A^(n-1) b]``, shape (n, n)."""
    columns = [b]
    for _ in range(a.shape[0] - 1):
        columns.append(a @ columns[-1])
    return np.column_stack(columns)


#: How far ``T A T^-1`` may be from ``A(theta)``, relative to the sizes, for T to be accepted.
RESIDUAL_TOLERANCE = 1e-8


def _require_controllable(a: np.ndarray, b: np.ndarray) -> None:
    """The Popov-Belevitch-Hautus test: (A, b) is controllable iff ``[A - lambda I, b]`` has
    full rank at every eigenvalue lambda of A. Unlike the controllability matrix's condition,
    which grows like the poles' spread to the power n, this stays well scaled."""
    n = a.shape[0]
    size = max(float(np.linalg.norm(np.column_stack([a, b]), 2)), 1e-300)
    for pole in np.linalg.eigvals(a):
        pencil = np.column_stack([a - pole * np.eye(n), b])
        smallest = np.linalg.svd(pencil, compute_uv=False)[-1]
        # Rank deficiency at the rounding level (an uncontrollable mode gives 0 up to it); a
        # badly scaled but controllable realization stays well above (seen: 7e-13 of |[A, b]|).
        if smallest <= 100.0 * n * np.finfo(float).eps * size:
            raise fail(
                "sys",
                f"not controllable from u, or too badly scaled to tell: the mode at s = {pole:.4g} "
                "is numerically unreachable (no companion form has all its states)",
            )


@dataclass(frozen=True)
class CompanionForm:
    """A controllable SISO system in mmac's companion form.

    Attributes
    ----------
    theta : ndarray, shape (n,)
        The last row of ``A(theta)``: the characteristic polynomial is
        ``s^n - theta[n-1] s^(n-1) - ... - theta[0]``.
    transform : ndarray, shape (n, n)
        ``T``: companion state ``x_c = T x`` from the system's state ``x``.
    output : ndarray, shape (n,)
        ``C T^-1``: the system's output in companion coordinates, ``y = output @ x_c + D u``.
    feedthrough : float
        ``D``.
    """

    theta: np.ndarray
    transform: np.ndarray
    output: np.ndarray
    feedthrough: float

    def to_companion(self, x: Any) -> np.ndarray:
        """System states, shape (n,) or (K, n), in companion coordinates."""
        result: np.ndarray = np.asarray(x, dtype=float) @ self.transform.T
        return result

    def from_companion(self, x_c: Any) -> np.ndarray:
        """Companion states (a result's ``x_p``, shape (K, n)) in the system's coordinates."""
        result: np.ndarray = np.linalg.solve(self.transform, np.asarray(x_c, dtype=float).T).T
        return result

    def output_of(self, x_c: Any, u: Any) -> np.ndarray:
        """The system's output ``y`` from companion states (K, n) and inputs (K,)."""
        result: np.ndarray = np.asarray(x_c, dtype=float) @ self.output + self.feedthrough * np.asarray(u)
        return result

    def plant(self, x0: Any = None, **options: Any) -> Plant:
        """The :class:`~mmac.Plant` of this form; ``x0`` in the system's coordinates (default
        zero), ``options`` as for ``Plant`` (disturbances, actuator, ...)."""
        from ..model.scenario import Plant

        start = np.zeros(self.theta.size) if x0 is None else np.asarray(x0, dtype=float)
        if start.shape != self.theta.shape:
            raise fail("x0", f"expected {self.theta.size} numbers (the system's states), got {start.shape}")
        return Plant(theta=self.theta.tolist(), x0=self.to_companion(start).tolist(), **options)


def _state_space(sys: Any) -> Any:
    """``sys`` as a continuous-time SISO python-control StateSpace, or a named error."""
    control = require_control()
    if isinstance(sys, control.TransferFunction):
        sys = control.tf2ss(sys)
    if not isinstance(sys, control.StateSpace):
        raise fail(
            "sys", f"expected a python-control StateSpace or TransferFunction, got {type(sys).__name__}"
        )
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise fail("sys", f"expected a SISO system, got {sys.ninputs} inputs and {sys.noutputs} outputs")
    if not sys.isctime(strict=False) or (sys.dt not in (0, None)):
        raise fail("sys", f"expected a continuous-time system, got dt = {sys.dt}")
    if sys.nstates == 0:
        raise fail("sys", "expected a system with at least one state (a pure gain has no plant to adapt)")
    return sys


def companion_form(sys: Any) -> CompanionForm:
    """The companion form of a controllable SISO python-control ``StateSpace`` or
    ``TransferFunction`` (a transfer function through :func:`control.tf2ss`).

    Raises
    ------
    ConfigurationError
        ``sys`` not SISO, not continuous-time, or not controllable (no companion form).
    """
    ss = _state_space(sys)
    a = np.asarray(ss.A, dtype=float)
    b = np.asarray(ss.B, dtype=float).reshape(-1)
    c = np.asarray(ss.C, dtype=float).reshape(-1)
    n = a.shape[0]
    _require_controllable(a, b)
    # det(sI - A) = s^n + a_{n-1} s^(n-1) + ... + a_0, so theta = -(a_0, ..., a_{n-1}).
    theta = -np.real(np.poly(a))[1:][::-1].copy()
    companion_a = companion(theta)
    companion_reachable = _controllability(companion_a, np.eye(n)[:, -1])
    transform = np.linalg.solve(_controllability(a, b).T, companion_reachable.T).T  # C_c C^-1
    # The companion form of a system whose poles span decades is ill-conditioned in itself
    # (its coefficients span many more); refuse it rather than return an inaccurate T.
    residual = np.linalg.norm(transform @ a - companion_a @ transform)
    scale = np.linalg.norm(companion_a) * np.linalg.norm(transform)
    if not residual <= RESIDUAL_TOLERANCE * scale:
        raise fail(
            "sys",
            f"its companion form is numerically ill-conditioned (|T A - A(theta) T| / (|A(theta)| |T|) "
            f"= {residual / scale:.1e}): the poles span too many decades for one companion form",
        )
    output = np.linalg.solve(transform.T, c)  # C T^-1, as a vector
    feedthrough = float(np.asarray(ss.D).item())
    return CompanionForm(theta=theta, transform=transform, output=output, feedthrough=feedthrough)


def poles_to_theta(poles: Any) -> np.ndarray:
    """The companion parameters theta, shape (n,), whose characteristic polynomial has these
    roots (complex ones in conjugate pairs)."""
    values = np.asarray(poles)
    if values.ndim != 1 or values.size == 0 or not np.all(np.isfinite(values)):
        raise fail("poles", f"expected a non-empty 1-d sequence of finite poles, got {poles!r:.80}")
    coefficients = np.poly(values)
    scale = max(float(np.max(np.abs(coefficients))), 1.0)
    if np.max(np.abs(np.imag(coefficients))) > 1e-9 * scale:
        raise fail("poles", "complex poles must come in conjugate pairs (the polynomial must be real)")
    theta: np.ndarray = -np.real(coefficients)[1:][::-1].copy()
    return theta


def reference_from_control(sys: Any, q: Any = None) -> ReferenceModel:
    """A reference model with the poles of ``sys`` (its input enters through ``e_n`` with unit
    gain, as every mmac reference model's does: only the denominator of ``sys`` is used)."""
    from ..model.scenario import ReferenceModel

    ss = _state_space(sys)
    poles = np.linalg.eigvals(np.asarray(ss.A, dtype=float))
    return ReferenceModel(theta=poles_to_theta(poles).tolist(), q=q)


def to_control(result: Result) -> Any:
    """``result`` as a python-control ``TimeResponseData``: outputs ``x_p[i]`` and ``x_m[i]``
    (plant and reference model states), the input ``u``, the states ``x_p[i]``; its
    ``plot()`` and ``to_pandas()`` then work as on python-control's own responses."""
    control = require_control()
    n = result.x_p.shape[1]
    outputs = np.vstack([result.x_p.T, result.x_m.T])
    labels = [f"x_p[{i}]" for i in range(n)] + [f"x_m[{i}]" for i in range(n)]
    return control.TimeResponseData(
        result.time,
        outputs,
        states=result.x_p.T,
        inputs=result.u[np.newaxis, :],
        output_labels=labels,
        state_labels=[f"x_p[{i}]" for i in range(n)],
        input_labels=["u"],
        title=f"mmac: {type(result.scenario.controller).__name__}",
        sysname="mmac",
        success=result.success,
        message=result.message,
    )


def transfer_function_coefficients(sys: Any) -> tuple[np.ndarray, np.ndarray]:
    """(numerator, denominator) of a SISO python-control system's transfer function, highest
    power first, made monic (both divided by the denominator's leading coefficient) and with
    the numerator's leading zeros dropped (below 1e-10 of its largest coefficient)."""
    control = require_control()
    if not (sys.ninputs == 1 and sys.noutputs == 1):
        raise fail("sys", f"expected a SISO system, got {sys.ninputs} inputs and {sys.noutputs} outputs")
    tf = control.tf(sys)
    numerator = np.atleast_1d(np.squeeze(np.asarray(tf.num[0][0], dtype=float)))
    denominator = np.atleast_1d(np.squeeze(np.asarray(tf.den[0][0], dtype=float)))
    # A realization in other coordinates leaves round-off where the numerator's leading
    # coefficients cancel: they are zeros, and keeping them would change m and give a k_p of
    # 1e-16 with a random sign.
    nonzero = np.flatnonzero(np.abs(numerator) > 1e-10 * np.abs(numerator).max(initial=0.0))
    if nonzero.size == 0:
        raise fail("sys", "expected a nonzero transfer function")
    numerator = numerator[nonzero[0] :]
    lead = denominator[0]
    return numerator / lead, denominator / lead
