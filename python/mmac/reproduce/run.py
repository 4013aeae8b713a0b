"""``mmac reproduce``: run the paper's experiments, draw its figures, write the report.

>>> import mmac.reproduce  # doctest: +SKIP
>>> done = mmac.reproduce.reproduce("mmac-results", only=["figure1"])  # doctest: +SKIP
>>> sorted(p.name for p in done.files)  # doctest: +SKIP
['figure1.png', 'report.json', 'report.md']
"""

from __future__ import annotations

import datetime
import pathlib
import sys
import time
from dataclasses import dataclass, field
from typing import IO, Any, Dict, List, Optional, Sequence

from .._core import __version__
from ..errors import ConfigurationError
from ..experiments.calibration import Calibration, calibrate, judge_claims
from ..experiments.fixed_adaptive import fixed_adaptive_figure
from ..experiments.open_choices import experiments_for
from ..experiments.paper import FIGURES, PaperRuns, PaperSettings
from ..experiments.reporting import FigureReport
from ..experiments.robustness import run_robustness_experiments
from ..experiments.sensitivity import sensitivity
from .report import render_json, render_markdown, report_data
from .report_robustness import robustness_data

__all__ = ["FORMATS", "STEPS", "Reproduction", "reproduce"]

#: What ``--only`` accepts, in the order they run: the seven figures, the fixed-versus-adaptive
#: comparison, the calibration of the open choices, the sensitivity table and the robustness
#: experiments (each with its figure).
STEPS: Sequence[str] = (*FIGURES, "fixed_adaptive", "calibration", "sensitivity", "robustness")
#: Image formats of the figures.
FORMATS: Sequence[str] = ("png", "pdf", "svg")
#: Resolution of raster figures: 9-inch figures come out about 1000 pixels wide, readable at
#: 100 % on a laptop screen.
DPI = 110


@dataclass
class Reproduction:
    """What :func:`reproduce` did.

    Attributes
    ----------
    out : pathlib.Path
        The output folder.
    files : list of pathlib.Path
        Every file written (figures, ``report.md``, ``report.json``).
    report : dict
        The contents of ``report.json``.
    figures : list of FigureReport
        The measured figures (with their runs in ``.data``).
    calibrations : list of Calibration
        The calibrations of the open choices, one per experiment.
    wall_time : float
        Seconds from start to the last file written.
    """

    out: pathlib.Path
    files: List[pathlib.Path] = field(default_factory=list)
    report: Dict[str, Any] = field(default_factory=dict)
    figures: List[FigureReport] = field(default_factory=list)
    calibrations: List[Calibration] = field(default_factory=list)
    wall_time: float = 0.0


class _Progress:
    """One line per step on ``stream``: rewritten in place on a terminal, appended otherwise."""

    def __init__(self, total: int, stream: Optional[IO[str]]) -> None:
        self.total, self.stream, self.done = total, stream, 0
        self.interactive = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.started = time.perf_counter()

    def begin(self, label: str) -> None:
        self.label, self.step_started = label, time.perf_counter()
        if self.stream is not None and self.interactive:
            self.stream.write(f"\r[{self.done + 1}/{self.total}] {label} ...\x1b[K")
            self.stream.flush()

    def end(self) -> None:
        self.done += 1
        if self.stream is None:
            return
        line = f"[{self.done}/{self.total}] {self.label} ({time.perf_counter() - self.step_started:.1f} s)"
        self.stream.write(("\r" + line + "\x1b[K\n") if self.interactive else line + "\n")
        self.stream.flush()


def _check_steps(only: Optional[Sequence[str]]) -> List[str]:
    if only is None or len(only) == 0:
        return list(STEPS)
    if isinstance(only, str):
        only = [only]
    unknown = [name for name in only if name not in STEPS]
    if unknown:
        raise ConfigurationError(
            f"only: unknown name {unknown[0]!r}; expected any of {', '.join(STEPS)}", field="only"
        )
    return [name for name in STEPS if name in only]


def _prepare_folder(out: Any) -> pathlib.Path:
    """Creates ``out`` and checks a file can be written there, before any work is done."""
    folder = pathlib.Path(out)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".mmac-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise ConfigurationError(f"out: cannot write to {str(folder)!r}: {reason}", field="out") from None
    return folder


def reproduce(
    out: Any = "mmac-results",
    *,
    only: Optional[Sequence[str]] = None,
    format: str = "png",
    settings: Optional[PaperSettings] = None,
    progress: Optional[IO[str]] = sys.stderr,
    quick: bool = False,
) -> Reproduction:
    """Runs the paper's experiments and writes one image per figure, ``report.md`` and
    ``report.json`` into ``out``.

    Parameters
    ----------
    out : str or path
        Output folder, created if missing.
    only : sequence of str, optional
        A subset of :data:`STEPS` (``"figure1"`` ... ``"figure7"``, ``"fixed_adaptive"``,
        ``"calibration"``, ``"sensitivity"``, ``"robustness"``); all if omitted. The report then
        covers only these.
        Without ``"calibration"`` every claim is judged at the defaults alone.
    format : {"png", "pdf", "svg"}
        Image format of the figures.
    settings : PaperSettings, optional
        Gains, input, square-wave period, run lengths, backend.
    progress : text stream or None
        Where the progress lines go (standard error by default; None for silence).
    quick : bool
        A smaller calibration (each experiment's ``quick_sizes``): 256 settings of Example 1
        instead of 4096, 64 of each time-varying experiment instead of 512.

    Raises
    ------
    ConfigurationError
        ``field="only"`` for an unknown name, ``field="format"`` for an unknown format,
        ``field="out"`` if the folder cannot be created or written to.
    ImportError
        If matplotlib is not installed.
    """
    started = time.perf_counter()
    steps = _check_steps(only)
    if format not in FORMATS:
        raise ConfigurationError(
            f"format: expected one of {', '.join(FORMATS)}, got {format!r}", field="format"
        )
    settings = settings if settings is not None else PaperSettings()
    runs = PaperRuns(settings)
    from ..plotting.calibration import plot_calibration
    from ..plotting.design import plot_fixed_adaptive_hybrid
    from ..plotting.paper import draw_paper_figure
    from ..plotting.robustness import plot_robustness
    from ..plotting.style import require_matplotlib

    require_matplotlib()  # an ImportError naming the extra to install, before any work

    folder = _prepare_folder(out)
    done = Reproduction(out=folder)
    calibrated = experiments_for(settings) if "calibration" in steps else []
    # One progress line per step, each calibrated experiment its own (and one for writing).
    bar = _Progress(len(steps) + max(len(calibrated) - 1, 0) + 1, progress)
    # Everything is measured and drawn before the first file is written, so a failure leaves
    # no half-written folder behind.
    drawings: Dict[str, Any] = {}
    table = None
    robustness = None
    for name in steps:
        if name == "fixed_adaptive":
            bar.begin("fixed and adaptive models: the paper's question (iv)")
            figure = fixed_adaptive_figure()
            drawings[name] = plot_fixed_adaptive_hybrid(figure.data)
            done.figures.append(figure)
            bar.end()
            continue
        if name == "calibration":
            for experiment in calibrated:
                bar.begin(f"calibration of {experiment.title}: which open choices give the paper's claims")
                calibration = calibrate(experiment, quick=quick)
                done.calibrations.append(calibration)
                drawings[f"calibration_{experiment.name}"] = plot_calibration(calibration)
                bar.end()
            continue
        if name == "sensitivity":
            bar.begin("sensitivity table: other gains and inputs")
            table = sensitivity(settings)
            bar.end()
            continue
        if name == "robustness":
            bar.begin("robustness: noise, disturbance, actuator lag, switching and tuning")
            experiments = run_robustness_experiments(
                varying_gain=settings.varying_gain,
                t_varying=settings.varying_t_final,
                square_period=settings.square_period,
            )
            drawings[name] = plot_robustness(experiments)
            robustness = robustness_data(experiments)
            bar.end()
            continue
        bar.begin(name)
        figure = FIGURES[name](runs)
        bar.label = figure.title
        drawings[name] = draw_paper_figure(figure)
        done.figures.append(figure)
        bar.end()
    judge_claims(done.figures, done.calibrations)
    bar.begin("writing the figures, report.md and report.json")
    images = {name: f"{name}.{format}" for name in drawings}
    meta = {
        "mmac_version": __version__,
        "generated": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "format": format,
        "steps": steps,
        "wall_time_s": round(time.perf_counter() - started, 2),
    }
    done.report = report_data(done.figures, images, table, settings, meta, robustness, done.calibrations)
    texts = {
        "report.json": render_json(done.report),
        "report.md": render_markdown(done.report, done.figures, settings),
    }
    for name, drawing in drawings.items():
        drawing.savefig(folder / images[name], dpi=DPI)
        done.files.append(folder / images[name])
    for file_name, text in texts.items():
        (folder / file_name).write_text(text, encoding="utf-8")
        done.files.append(folder / file_name)
    bar.end()
    done.wall_time = time.perf_counter() - started
    return done
