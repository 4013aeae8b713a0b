"""``mmac.sweep_job``, the public path of :mod:`mmac.sweep.job` (where it lives now)."""

import sys as _sys

from .sweep.job import *  # noqa: F403  (what type checkers read)
from .sweep.job import __all__ as __all__

# One module object under both names, so private helpers and monkeypatching agree.
_sys.modules[__name__] = _sys.modules["mmac.sweep.job"]
