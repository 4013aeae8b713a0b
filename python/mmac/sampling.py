"""``mmac.sampling``, the public path of :mod:`mmac.sweep.sampling` (where it lives now)."""

import sys as _sys

from .sweep.sampling import *  # noqa: F403  (what type checkers read)
from .sweep.sampling import __all__ as __all__

# One module object under both names, so private helpers and monkeypatching agree.
_sys.modules[__name__] = _sys.modules["mmac.sweep.sampling"]
