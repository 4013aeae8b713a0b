"""What the Python benchmarks share: writing their table as JSON."""

from __future__ import annotations

import json
from typing import Any, Dict, Optional


def write_json(
    path: Optional[str], rows: Any, repeats: Optional[int] = None, unit: str = "ns per run-step"
) -> None:
    """Writes ``rows`` in `unit` (for timings, the minimum of ``repeats``) to ``path``, if given."""
    if not path:
        return
    table: Dict[str, Any] = {"unit": unit}
    if repeats is not None:
        table["repeats"] = repeats
    table["rows"] = rows
    with open(path, "w", encoding="utf-8") as out:
        json.dump(table, out, indent=2)
    print(f"wrote {path}")
