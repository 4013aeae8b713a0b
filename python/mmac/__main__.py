"""``python -m mmac`` is the ``mmac`` command."""

import sys

from .cli import main

sys.exit(main())
