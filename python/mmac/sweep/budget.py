"""How much memory one call may allocate: estimated before anything is allocated, refused past
a budget with a clear error instead of an abort (or the kernel's OOM killer) half-way through.

The budget is the environment variable ``MMAC_MEMORY_BUDGET`` if it is set (bytes, or with a
suffix K, M, G or T: ``16G``); otherwise :data:`DEFAULT_BUDGET` bytes, or half of what the
process may use if that is less: half the machine's physical memory, half its address-space or
data limit (``ulimit -v`` / ``-d``, ``resource.setrlimit``) when one is set. The
estimates are deliberately simple upper bounds of what the call keeps: a sweep keeps about
:data:`BYTES_PER_RUN` per run (metrics, status, message, step count; measured on a 300 000-run
sweep) plus its inputs, and each traced run its whole record.
"""

from __future__ import annotations

import math
import os
import re

from ..model._validate import fail

__all__ = [
    "BYTES_PER_RUN",
    "DEFAULT_BUDGET",
    "available_memory",
    "ENV",
    "memory_budget",
    "record_bytes",
    "require_within_budget",
]

#: The default budget: 8 GiB.
DEFAULT_BUDGET = 8 * 2**30
#: The environment variable that overrides it.
ENV = "MMAC_MEMORY_BUDGET"
#: What a sweep keeps per run at its peak besides its inputs and traces (measured: 0.36 KB
#: on 300 000 runs; 1.15 KB before the core boxed the per-run summary's optional trace).
BYTES_PER_RUN = 450

_SUFFIX = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def memory_budget() -> float:
    """The budget in bytes: ``MMAC_MEMORY_BUDGET`` if set, else the smaller of
    :data:`DEFAULT_BUDGET` and half of :func:`available_memory`.

    Raises
    ------
    ConfigurationError
        If the variable is set to something that is not a positive size.
    """
    text = os.environ.get(ENV, "").strip()
    if not text:
        return min(float(DEFAULT_BUDGET), 0.5 * available_memory())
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


def available_memory() -> float:
    """What this process may allocate at most (bytes): the smaller of the physical memory and
    the soft address-space and data limits; infinity where none of them can be read."""
    limits = [math.inf]
    try:
        limits.append(float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")))
    except (AttributeError, ValueError, OSError):  # not POSIX
        pass
    try:
        import resource
    except ImportError:  # Windows
        return min(limits)
    for name in ("RLIMIT_AS", "RLIMIT_DATA"):
        kind = getattr(resource, name, None)
        if kind is None:
            continue
        soft, _ = resource.getrlimit(kind)
        if soft != resource.RLIM_INFINITY and soft > 0:
            limits.append(float(soft))
    return min(limits)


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


def output_record_bytes(n: int, m: int, n_models: int, steps: float, record_every: int) -> float:
    """One input-output run's whole record (the core's ``record_width``): time, y, y_m, u, the
    prediction error, x_p, alpha, theta_hat, the models' theta_i and the identified and the
    plant's transfer functions at every recorded time."""
    width = 5 + n + n_models * (1 + 2 * n) + 2 * n + 2 * (n + m + 2)
    return (steps / max(record_every, 1) + 2) * width * 8.0


def record_bytes(n: int, n_models: int, steps: float, record_every: int) -> float:
    """An upper bound of one run's whole record: every recorded time holds time, x_p, x_m,
    theta_hat, theta_p, u, k (n each or one), and for a bank alpha, the models' parameters,
    sigma_min(E) and the active model."""
    width = 5 * n + 3 + n_models * (n + 1)
    return (steps / max(record_every, 1) + 2) * width * 8.0
