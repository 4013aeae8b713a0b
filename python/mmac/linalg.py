"""``mmac.linalg``, the public path of :mod:`mmac.model.linalg` (where it lives now)."""

import sys as _sys

from .model.linalg import *  # noqa: F403  (what type checkers read)
from .model.linalg import __all__ as __all__

# One module object under both names, so private helpers and monkeypatching agree.
_sys.modules[__name__] = _sys.modules["mmac.model.linalg"]
