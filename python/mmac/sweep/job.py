"""``mmac sweep CONFIG.toml``: run every method of a sweep configuration over the same sampled
variations and write the per-run table, the summary and the distribution plot."""

from __future__ import annotations

import json
import math
import pathlib
from typing import Any, Dict, List, Optional

from ..errors import ConfigurationError
from ..model._validate import fail
from .config import SweepConfig
from .result import Comparison
from .runner import compare

__all__ = ["TABLE_FORMATS", "run_config", "summary_markdown"]

#: Formats of the per-run table.
TABLE_FORMATS = ("csv", "parquet")


def _executor(scheduler: Optional[str]) -> Any:
    """A Dask client's executor for the scheduler at ``scheduler`` (e.g. tcp://host:8786)."""
    if scheduler is None:
        return None, None
    try:
        import distributed
    except ImportError:
        raise ConfigurationError(
            "scheduler: a Dask scheduler needs the distributed package: pip install distributed",
            field="scheduler",
        ) from None
    try:
        client = distributed.Client(scheduler, timeout="10s")  # type: ignore[no-untyped-call]
    except (OSError, TimeoutError) as error:
        raise ConfigurationError(
            f"scheduler: cannot reach {scheduler!r}: {error}", field="scheduler"
        ) from None
    return client, client.get_executor()  # type: ignore[no-untyped-call]


def summary_markdown(comparison: Comparison) -> str:
    """Quantiles of each metric for each method, as Markdown tables (one per metric)."""
    lines: List[str] = []
    summaries = comparison.summary()
    metrics = [m for m in next(iter(summaries.values())) if m != "success"]
    for metric in metrics:
        lines += [
            f"### {metric}",
            "",
            "| method | reached | mean | 5 % | 25 % | median | 75 % | 95 % |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for method, summary in summaries.items():
            row = summary[metric]

            def cell(key: str, row: Dict[str, float] = row) -> str:
                value = row[key]
                return "—" if math.isnan(value) else f"{value:.4g}"

            lines.append(
                f"| {method} | {100 * row['reached']:.1f} % | "
                + " | ".join(cell(key) for key in ("mean", "q5", "q25", "q50", "q75", "q95"))
                + " |"
            )
        lines.append("")
    failed = {m: 1.0 - s["success"]["fraction"] for m, s in summaries.items()}
    lines.append("Failed runs: " + ", ".join(f"{m} {100 * f:.1f} %" for m, f in failed.items()) + ".")
    return "\n".join(lines) + "\n"


def _write_table(comparison: Comparison, folder: pathlib.Path, table_format: str) -> pathlib.Path:
    """``runs.csv`` or ``runs.parquet`` in ``folder``: every method's runs in one table."""
    table = comparison.to_pandas()
    path = folder / f"runs.{table_format}"
    if table_format == "csv":
        table.to_csv(path)
        return path
    try:
        table.to_parquet(path)
    except ImportError:
        raise fail("format", "parquet needs pyarrow: pip install pyarrow") from None
    return path


def _nan_to_none(value: Any) -> Any:
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, dict):
        return {k: _nan_to_none(v) for k, v in value.items()}
    return value


def run_config(
    config: SweepConfig,
    out: Any,
    *,
    workers: Optional[int] = None,
    scheduler: Optional[str] = None,
    table_format: str = "csv",
    progress: bool = True,
    store: Any = None,
) -> Dict[str, Any]:
    """Runs ``config`` and writes into the folder ``out``: ``runs.csv`` (or ``runs.parquet``:
    one row per method and run, the varied inputs and the metrics), ``summary.md`` and
    ``summary.json`` (quantiles per method and metric), ``distributions.png``.

    With ``store`` (a folder), every method's runs go to disk chunk by chunk as they finish
    (see :func:`mmac.sweep`'s ``store``): memory stays bounded, the same command resumes an
    interrupted sweep, and the store, one Parquet table per method, replaces ``runs.csv``
    (the summary and the plot read it a column at a time). The configuration's traces are
    not kept then.

    Parameters
    ----------
    workers : int, optional
        Threads of the local run (default: every core).
    scheduler : str, optional
        Address of a Dask scheduler; the chunks of runs go to its workers.
    table_format : {"csv", "parquet"}
    store : str or os.PathLike, optional

    Returns
    -------
    dict
        ``comparison`` (the :class:`~mmac.Comparison`), ``files`` (paths written).
    """
    if table_format not in TABLE_FORMATS:
        raise ConfigurationError(
            f"format: expected one of {', '.join(TABLE_FORMATS)}, got {table_format!r}", field="format"
        )
    folder = pathlib.Path(out)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigurationError(
            f"out: cannot write to {str(folder)!r}: {error.strerror or error}", field="out"
        ) from None
    client, executor = _executor(scheduler)
    try:
        comparison = compare(
            config.scenarios(),
            overrides=config.overrides(),
            executor=executor,
            threads=workers,
            traces=0 if store is not None else config.traces,
            seeds=config.noise_seed,
            progress=progress,
            store=store,
        )
    finally:
        if client is not None:
            client.close()
    files = [pathlib.Path(store)] if store is not None else [_write_table(comparison, folder, table_format)]
    (folder / "summary.md").write_text(summary_markdown(comparison), encoding="utf-8")
    (folder / "summary.json").write_text(
        json.dumps(_nan_to_none(comparison.summary()), indent=2, allow_nan=False) + "\n", encoding="utf-8"
    )
    files += [folder / "summary.md", folder / "summary.json"]
    comparison.plot().savefig(folder / "distributions.png", dpi=110)
    files.append(folder / "distributions.png")
    return {"comparison": comparison, "files": files}
