"""``mmac.report_robustness``: the public path of :mod:`mmac.reproduce.report_robustness`."""

import sys as _sys

from .reproduce.report_robustness import *  # noqa: F403  (what type checkers read)
from .reproduce.report_robustness import __all__ as __all__

# One module object under both names, so private helpers and monkeypatching agree.
_sys.modules[__name__] = _sys.modules["mmac.reproduce.report_robustness"]
