"""``mmac.placement``, the public path of :mod:`mmac.model.placement` (where it lives now)."""

import sys as _sys
from typing import TYPE_CHECKING

from .model.placement import *  # noqa: F403  (what type checkers read)
from .model.placement import __all__ as __all__

if TYPE_CHECKING:  # at run time mmac/__init__.py attaches it (model.placement imports no simulation)
    from .simulation import excitation as excitation

# One module object under both names, so private helpers and monkeypatching agree.
_sys.modules[__name__] = _sys.modules["mmac.model.placement"]
