"""``mmac.controllers``, the public path of :mod:`mmac.model.controllers` (where it lives now)."""

import sys as _sys

from .model.controllers import *  # noqa: F403  (what type checkers read)
from .model.controllers import __all__ as __all__

# One module object under both names, so private helpers and monkeypatching agree.
_sys.modules[__name__] = _sys.modules["mmac.model.controllers"]
