"""``mmac.noise``, the public path of :mod:`mmac.model.noise` (where it lives now)."""

import sys as _sys

from .model.noise import *  # noqa: F403  (what type checkers read)
from .model.noise import __all__ as __all__

# One module object under both names, so private helpers and monkeypatching agree.
_sys.modules[__name__] = _sys.modules["mmac.model.noise"]
