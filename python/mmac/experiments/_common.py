"""Small helpers the experiments share: rounding for tables, RMS over a window, Markdown."""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence

import numpy as np

__all__ = ["markdown_table", "rms", "rounded", "significant"]


def rounded(values: Any, digits: int = 4) -> List[float]:
    """``values`` as a list of floats rounded to ``digits`` decimals (for table cells)."""
    return [round(float(v), digits) for v in np.ravel(values)]


def significant(value: float, digits: int = 3) -> float:
    """``value`` to ``digits`` significant figures (NaN and infinities unchanged)."""
    value = float(value)
    return float(f"{value:.{digits}g}") if np.isfinite(value) else value


def rms(time: np.ndarray, values: np.ndarray, since: Optional[float] = None) -> float:
    """Root mean square of the norm of ``values`` (shape (K,) or (K, m)) over the recorded
    times ``time`` (shape (K,), uniform) from ``since`` on (the whole run if None)."""
    values = np.asarray(values, dtype=float)
    norms = np.linalg.norm(values, axis=1) if values.ndim == 2 else np.abs(values)
    window = np.ones(len(time), dtype=bool) if since is None else np.asarray(time) >= since
    return float(np.sqrt(np.mean(norms[window] ** 2)))


def markdown_table(rows: Sequence[Dict[str, Any]]) -> str:
    """A GitHub-flavoured Markdown table of ``rows`` (dicts with the same keys); pipes in cells are
    escaped."""
    header = list(rows[0])

    def cell(value: Any) -> str:
        # A bare "|" (as in |e_c|) would end the cell.
        return str(value).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(k) for k in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(row[k]) for k in header) + " |" for row in rows]
    return "\n".join(lines)
