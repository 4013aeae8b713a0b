"""``mmac.robust``, the public path of :mod:`mmac.model.robust` (where it lives now)."""

import sys as _sys

from .model.robust import *  # noqa: F403  (what type checkers read)
from .model.robust import __all__ as __all__

# One module object under both names, so private helpers and monkeypatching agree.
_sys.modules[__name__] = _sys.modules["mmac.model.robust"]
