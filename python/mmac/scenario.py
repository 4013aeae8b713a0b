"""``mmac.scenario``, the public path of :mod:`mmac.model.scenario` (where it lives now)."""

import sys as _sys

from .model.scenario import *  # noqa: F403  (what type checkers read)
from .model.scenario import __all__ as __all__

# One module object under both names, so private helpers and monkeypatching agree.
_sys.modules[__name__] = _sys.modules["mmac.model.scenario"]
