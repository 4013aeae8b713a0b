"""How much memory one call may allocate: estimated before anything is allocated, refused past
a budget with a clear error instead of an abort (or the kernel's OOM killer) half-way through.

The budget is :data:`DEFAULT_BUDGET` bytes unless the environment variable
``MMAC_MEMORY_BUDGET`` says otherwise (bytes, or with a suffix K, M, G or T: ``16G``). The
estimates are deliberately simple upper bounds of what the call keeps: a sweep keeps about
:data:`BYTES_PER_RUN` per run (metrics, status, message, step count; measured on a 400 000-run
sweep) plus its inputs, and each traced run its whole record.
"""

from __future__ import annotations

import os
import re

from ..model._validate import fail

__all__ = [
    "BYTES_PER_RUN",
    "DEFAULT_BUDGET",
    "ENV",
    "memory_budget",
    "record_bytes",
    "require_within_budget",
]

#: The default budget: 8 GiB.
DEFAULT_BUDGET = 8 * 2**30
#: The environment variable that overrides it.
ENV = "MMAC_MEMORY_BUDGET"
#: What a sweep keeps per run besides its inputs and traces (measured: 1.03-1.18 KB).
BYTES_PER_RUN = 1200

_SUFFIX = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def memory_budget() -> float:
    """The budget in bytes: ``MMAC_MEMORY_BUDGET`` if set, else :data:`DEFAULT_BUDGET`.

    Raises
    ------
    ConfigurationError
        If the variable is set to something that is not a positive size.
    """
    text = os.environ.get(ENV, "").strip()
    if not text:
        return float(DEFAULT_BUDGET)
    match = re.fullmatch(r"([0-9.eE+]+)\s*([KMGT]?)i?B?", text.upper())
    value = None
    if match:
        try:
            value = float(match.group(1)) * _SUFFIX[match.group(2)]
        except ValueError:
            value = None
    if value is None or not value > 0.0 or value == float("inf"):
        raise fail(ENV, f"expected a positive number of bytes (or with K, M, G, T), got {text!r}")
    return value


def _size(nbytes: float) -> str:
    for unit, scale in (("TiB", 2.0**40), ("GiB", 2.0**30), ("MiB", 2.0**20), ("KiB", 2.0**10)):
        if nbytes >= scale:
            return f"{nbytes / scale:.3g} {unit}"
    return f"{nbytes:.0f} bytes"


def require_within_budget(nbytes: float, what: str, field: str) -> None:
    """Refuses a call that would allocate about ``nbytes`` (what: a phrase for the message,
    "a sweep of 10000000 runs") if that exceeds :func:`memory_budget`, naming ``field``."""
    budget = memory_budget()
    if nbytes > budget:
        raise fail(
            field,
            f"{what} needs about {_size(nbytes)}, over the memory budget of {_size(budget)} "
            f"(set {ENV} to allow more, or split the call)",
        )


def record_bytes(n: int, n_models: int, steps: float, record_every: int) -> float:
    """An upper bound of one run's whole record: every recorded time holds time, x_p, x_m,
    theta_hat, theta_p, u, k (n each or one), and for a bank alpha, the models' parameters,
    sigma_min(E) and the active model."""
    width = 5 * n + 3 + n_models * (n + 1)
    return (steps / max(record_every, 1) + 2) * width * 8.0
