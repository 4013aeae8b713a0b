"""What the Python benchmarks share: writing their table as JSON."""

from __future__ import annotations

import json
from typing import Any, Optional


def write_json(path: Optional[str], rows: Any, repeats: int) -> None:
    """Writes ``rows`` (ns per run-step, the minimum of ``repeats``) to ``path``, if given."""
    if not path:
        return
    with open(path, "w", encoding="utf-8") as out:
        json.dump({"unit": "ns per run-step", "repeats": repeats, "rows": rows}, out, indent=2)
    print(f"wrote {path}")
