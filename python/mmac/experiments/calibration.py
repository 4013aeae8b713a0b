"""Calibration of what the paper leaves open: under which settings do its numbers hold?

The paper states convergence times ("about 16 s", "about 3 s") without the initial state, the
gains, the reference input or the band they were measured with. One run under our defaults
tests each claim at one arbitrary point of that space. Here each experiment declares the space
of settings a reader would accept as "what the authors might have used" (:class:`OpenChoice`,
each range with its reason), sweeps it with :func:`mmac.sweep`, and reports per claim:

* ``share``: the fraction of the sampled space where the claim holds;
* ``ranking``: which choices matter, by the correlation ratio eta^2 = Var(E[y | bin]) / Var(y)
  of the claim's measured quantity y over 8 quantile bins of each choice (a first-order,
  variance-based sensitivity measure; 1 means the choice alone explains y);
* ``region``: where the claim holds (the 10-90 % range of each influential choice among the
  settings where it holds);
* ``reproducing``: the setting nearest to our defaults where it holds, and likewise for all
  of the experiment's claims at once;
* a three-way :func:`verdict`.

A calibration also draws each quantitative claim's quantity over its two most influential
continuous choices on a grid, the others at their defaults (:func:`mmac.plotting.calibration`).

Every sample's runs are the core's (RK4, dt = 1e-3, every step), whatever the reproduction's
backend: thousands of 30 s runs take seconds there and hours in the NumPy reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from .reporting import ABOUT_TOLERANCE, FigureReport

__all__ = [
    "HOLDS",
    "HOLDS_SOMEWHERE",
    "FAILED",
    "HOLDS_NOWHERE",
    "VERDICTS",
    "Calibration",
    "CalibratedClaim",
    "Experiment",
    "OpenChoice",
    "calibrate",
    "correlation_ratio",
    "judge_claims",
    "verdict",
    "with_defaults",
]

#: The three verdicts: under the defaults and in most of the space; somewhere in the space but
#: not both of those; nowhere in the space searched.
HOLDS, HOLDS_SOMEWHERE, HOLDS_NOWHERE = "holds", "holds under some open choices", "does not hold under any"
VERDICTS: Tuple[str, str, str] = (HOLDS, HOLDS_SOMEWHERE, HOLDS_NOWHERE)
#: Quantile bins per choice for the correlation ratio, and the quantiles that bound a region.
_BINS = 8
_REGION_QUANTILES = (0.1, 0.9)


def verdict(holds_at_default: bool, share: float) -> str:
    """The three-way verdict of a claim that holds at the defaults or not, and in ``share``
    (in [0, 1]) of the space searched: :data:`HOLDS` needs both the defaults and more than
    half of the space; :data:`HOLDS_NOWHERE` means no sampled setting."""
    if not 0.0 <= share <= 1.0:
        raise ValueError(f"share: expected a fraction in [0, 1], got {share!r}")
    if share == 0.0 and not holds_at_default:
        return HOLDS_NOWHERE
    if holds_at_default and share > 0.5:
        return HOLDS
    return HOLDS_SOMEWHERE


@dataclass(frozen=True)
class OpenChoice:
    """One setting the paper does not give, with the range a reader would accept.

    Attributes
    ----------
    name : str
        The key of the setting (``"alpha_gain"``).
    description : str
        What it is, for the report.
    default : float
        Our default (what ``mmac reproduce`` uses); inside the range.
    low, high : float
        The range, or, with ``values``, its smallest and largest value.
    log : bool
        Sample (and grid) uniformly in log(value): for gains, whose effect is multiplicative.
    values : tuple of float, optional
        A discrete choice: sampled uniformly among these.
    why : str
        Why this range.
    group : bool
        Whether runs with different values need different scenarios (the reference input, Q)
        rather than a sweep field; sampling draws few values of these and sweeps the others.
    """

    name: str
    description: str
    default: float
    low: float
    high: float
    why: str
    log: bool = False
    values: Optional[Tuple[float, ...]] = None
    group: bool = False

    def __post_init__(self) -> None:
        if self.values is not None:
            object.__setattr__(self, "low", min(self.values))
            object.__setattr__(self, "high", max(self.values))
        if not (self.low <= self.high and (not self.log or self.low > 0.0)):
            raise ValueError(
                f"{self.name}: expected 0 < low <= high for a log range, got {self.low}, {self.high}"
            )

    def contains(self, value: float) -> bool:
        """Whether ``value`` is one of the choice's values or inside its range."""
        if self.values is not None:
            return value in self.values
        return self.low <= value <= self.high

    def sample(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """``size`` values drawn uniformly (in log for ``log``), shape (size,)."""
        if self.values is not None:
            return rng.choice(np.asarray(self.values, dtype=float), size)
        if self.log:
            return np.exp(rng.uniform(math.log(self.low), math.log(self.high), size))
        return rng.uniform(self.low, self.high, size)

    def grid(self, points: int) -> np.ndarray:
        """``points`` evenly spaced values over the range (the discrete values themselves)."""
        if self.values is not None:
            return np.asarray(sorted(self.values), dtype=float)
        if self.log:
            return np.geomspace(self.low, self.high, points)
        return np.linspace(self.low, self.high, points)

    def scaled(self, value: np.ndarray) -> np.ndarray:
        """``value`` mapped to [0, 1] over the range (in log for ``log``), for distances."""
        if self.high == self.low:
            return np.zeros_like(value, dtype=float)
        value = np.asarray(value, dtype=float)
        if self.log:
            scaled: np.ndarray = (np.log(value) - math.log(self.low)) / (
                math.log(self.high) - math.log(self.low)
            )
            return scaled
        position: np.ndarray = (value - self.low) / (self.high - self.low)
        return position

    def to_dict(self) -> Dict[str, Any]:
        data: Dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "default": self.default,
            "low": self.low,
            "high": self.high,
            "scale": "log" if self.log else "linear",
            "why": self.why,
        }
        if self.values is not None:
            data["values"] = list(self.values)
        return data


#: Measured columns, each of shape (R,): an experiment's quantities, and :data:`FAILED`.
Columns = Dict[str, np.ndarray]
#: The column that says (bool) where a run of the setting failed (diverged); such a setting's
#: quantities are NaN, so no claim holds there.
FAILED = "failed"


@dataclass(frozen=True)
class CalibratedClaim:
    """A claim of the paper as a function of the measured columns of many settings.

    Attributes
    ----------
    figure : str
        The figure whose claim this is (``"figure2"``).
    statement : str
        The claim's statement, exactly as in the figure's report.
    quantity : str
        What ``measure`` returns, with its unit (the contour figure's colour).
    holds : callable
        Columns -> bool array, shape (R,).
    measure : callable
        Columns -> float array, shape (R,): the quantity judged (NaN where not reached or the
        run failed).
    paper_value : float, optional
        The paper's number, for a quantitative claim, or the boundary of an ordering (a ratio
        of 1): drawn as a contour on the claim's map.
    tolerance : float
        The relative band drawn around ``paper_value`` (dashed): "about" claims' 25 %, 0 for
        an ordering.
    not_reached : float, optional
        What a NaN of ``measure`` counts as in the ranking (the run length, for times: "never"
        is late, not missing); None leaves those settings out.
    """

    figure: str
    statement: str
    quantity: str
    holds: Callable[[Columns], np.ndarray]
    measure: Callable[[Columns], np.ndarray]
    paper_value: Optional[float] = None
    not_reached: Optional[float] = None
    tolerance: float = ABOUT_TOLERANCE


@dataclass(frozen=True)
class Experiment:
    """An experiment with the space of its open choices and its claims.

    ``evaluate(settings)`` runs the experiment for R settings (a dict from choice name to an
    array of shape (R,); a missing choice takes its default) and returns the measured columns.
    ``sizes`` and ``quick_sizes`` are :func:`calibrate`'s (groups, per_group, grid) by
    default and with ``quick``: what a few seconds of runs afford for this experiment.
    """

    name: str
    title: str
    choices: Tuple[OpenChoice, ...]
    claims: Tuple[CalibratedClaim, ...]
    evaluate: Callable[[Mapping[str, np.ndarray]], Columns]
    sizes: Tuple[int, int, int] = (32, 128, 16)
    quick_sizes: Tuple[int, int, int] = (8, 32, 8)

    def defaults(self) -> Dict[str, float]:
        return {c.name: c.default for c in self.choices}

    def choice(self, name: str) -> OpenChoice:
        return next(c for c in self.choices if c.name == name)


def with_defaults(given: Mapping[str, np.ndarray], choices: Sequence[OpenChoice]) -> Dict[str, np.ndarray]:
    """Every choice's values as floats, shape (R,): the given ones, the defaults for the others
    (what an ``evaluate`` receives may name only some choices)."""
    size = len(next(iter(given.values())))
    return {c.name: np.asarray(given.get(c.name, np.full(size, c.default)), dtype=float) for c in choices}


def correlation_ratio(x: np.ndarray, y: np.ndarray, bins: int = _BINS) -> float:
    """eta^2 = Var(E[y | bin of x]) / Var(y) over quantile bins of ``x`` (each distinct value
    its own bin when x takes at most ``bins`` values); NaN entries of y are left out; 0 when
    y does not vary."""
    keep = np.isfinite(y)
    x, y = np.asarray(x, dtype=float)[keep], np.asarray(y, dtype=float)[keep]
    if y.size < 2 or float(np.var(y)) == 0.0:
        return 0.0
    distinct = np.unique(x)
    if distinct.size <= bins:
        labels = np.searchsorted(distinct, x)
    else:
        edges = np.quantile(x, np.linspace(0.0, 1.0, bins + 1)[1:-1])
        labels = np.searchsorted(edges, x, side="right")
    between = sum((labels == k).sum() * (y[labels == k].mean() - y.mean()) ** 2 for k in np.unique(labels))
    return float(between / (y.size * np.var(y)))


@dataclass
class Calibration:
    """What :func:`calibrate` measured for one experiment.

    Attributes
    ----------
    experiment : Experiment
    settings : dict of str to ndarray, shape (R,)
        The sampled settings; row 0 is the defaults.
    columns : dict of str to ndarray, shape (R,)
        The measured columns.
    claims : list of dict
        Per claim: ``figure``, ``statement``, ``quantity``, ``paper_value``, ``verdict``,
        ``holds_at_default``, ``measured_at_default``, ``share``, ``share_of_completed``
        (among the settings whose runs did not diverge), ``space_size``, ``ranking`` (choice,
        eta_squared; most influential first), ``region`` (choice -> low, high among the
        settings where it holds, or None) and ``reproducing`` (the holding setting nearest
        the defaults, or None).
    all_claims : dict
        The same for all claims at once: ``share``, ``count``, ``reproducing``.
    maps : list of dict
        Per quantitative claim: ``statement``, ``quantity``, ``paper_value``, ``x``/``y``
        (choice names), ``x_values`` (shape (kx,)), ``y_values`` (shape (ky,)), ``z`` (shape
        (ky, kx), NaN where not reached), ``default`` (x, y).
    """

    experiment: Experiment
    settings: Dict[str, np.ndarray]
    columns: Columns
    claims: List[Dict[str, Any]] = field(default_factory=list)
    all_claims: Dict[str, Any] = field(default_factory=dict)
    maps: List[Dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> Dict[str, Any]:
        """Plain data for ``report.json`` (no arrays, no NaN)."""
        return {
            "experiment": self.experiment.name,
            "title": self.experiment.title,
            "space": [c.to_dict() for c in self.experiment.choices],
            "space_size": len(self.settings[self.experiment.choices[0].name]),
            "failed_share": float(np.mean(self.columns[FAILED])) if FAILED in self.columns else 0.0,
            "claims": self.claims,
            "all_claims": self.all_claims,
            "maps": [
                {
                    k: v
                    for k, v in m.items()
                    if k in ("statement", "quantity", "paper_value", "x", "y", "default")
                }
                for m in self.maps
            ],
        }


def _sample(experiment: Experiment, groups: int, per_group: int, seed: int) -> Dict[str, np.ndarray]:
    """``groups`` draws of the group choices, each with ``per_group`` draws of the others;
    row 0 (group 0's first row) is the defaults."""
    rng = np.random.default_rng(seed)
    total = groups * per_group
    settings: Dict[str, np.ndarray] = {}
    for choice in experiment.choices:
        if choice.group:
            values = np.repeat(choice.sample(rng, groups), per_group)
            values[:per_group] = choice.default
        else:
            values = choice.sample(rng, total)
            values[0] = choice.default
        settings[choice.name] = values
    return settings


def _setting(experiment: Experiment, settings: Mapping[str, np.ndarray], row: int) -> Dict[str, float]:
    return {c.name: float(settings[c.name][row]) for c in experiment.choices}


def _nearest_default(
    experiment: Experiment, settings: Mapping[str, np.ndarray], mask: np.ndarray
) -> Optional[Dict[str, float]]:
    """The setting among ``mask`` nearest the defaults, each choice scaled to [0, 1]."""
    rows = np.flatnonzero(mask)
    if rows.size == 0:
        return None
    distance = np.zeros(rows.size)
    for c in experiment.choices:
        distance += (c.scaled(settings[c.name][rows]) - c.scaled(np.array(c.default))) ** 2
    return _setting(experiment, settings, int(rows[np.argmin(distance)]))


def _ranking(
    experiment: Experiment, settings: Mapping[str, np.ndarray], y: np.ndarray
) -> List[Dict[str, Any]]:
    ranked = [
        {"choice": c.name, "eta_squared": correlation_ratio(settings[c.name], y)}
        for c in experiment.choices
        if c.high > c.low
    ]
    return sorted(ranked, key=lambda r: -r["eta_squared"])


def _region(
    experiment: Experiment, settings: Mapping[str, np.ndarray], mask: np.ndarray, names: Sequence[str]
) -> Dict[str, Any]:
    if not mask.any():
        return {name: None for name in names}
    region = {}
    for name in names:
        low, high = np.quantile(settings[name][mask], _REGION_QUANTILES)
        region[name] = {"low": float(low), "high": float(high)}
    return region


def _finite(value: float) -> Optional[float]:
    return float(value) if math.isfinite(value) else None


def _map_settings(
    experiment: Experiment, x: OpenChoice, y: OpenChoice, points: int
) -> Tuple[np.ndarray, np.ndarray, Dict[str, np.ndarray]]:
    xs, ys = x.grid(points), y.grid(points)
    gx, gy = np.meshgrid(xs, ys)
    settings = {c.name: np.full(gx.size, c.default) for c in experiment.choices}
    settings[x.name], settings[y.name] = gx.ravel(), gy.ravel()
    return xs, ys, settings


def calibrate(
    experiment: Experiment,
    *,
    quick: bool = False,
    groups: Optional[int] = None,
    per_group: Optional[int] = None,
    grid: Optional[int] = None,
    seed: int = 0,
) -> Calibration:
    """Samples ``experiment``'s space (``groups`` x ``per_group`` settings, row 0 the
    defaults; the experiment's ``sizes``, or ``quick_sizes`` with ``quick``, where not given),
    judges every claim on every setting, ranks the choices, and maps each claim with a
    ``paper_value`` over its two most influential continuous choices on a ``grid`` x ``grid``
    grid.

    Raises
    ------
    ValueError
        If a size is not a positive integer, or if the defaults are outside the space.
    """
    default_sizes = experiment.quick_sizes if quick else experiment.sizes
    groups, per_group, grid = (
        given if given is not None else fallback
        for given, fallback in zip((groups, per_group, grid), default_sizes)
    )
    for name, value in (("groups", groups), ("per_group", per_group), ("grid", grid)):
        if not (isinstance(value, int) and value >= 1):
            raise ValueError(f"{name}: expected a positive integer, got {value!r}")
    outside = [c.name for c in experiment.choices if not c.contains(c.default)]
    if outside:
        raise ValueError(f"{experiment.name}: the default of {', '.join(outside)} is outside its range")
    settings = _sample(experiment, groups, per_group, seed)
    columns = experiment.evaluate(settings)
    done = Calibration(experiment, settings, columns)
    size = groups * per_group
    every = np.ones(size, dtype=bool)
    completed = ~np.asarray(columns.get(FAILED, np.zeros(size, dtype=bool)), dtype=bool)
    for claim in experiment.claims:
        holds = np.asarray(claim.holds(columns), dtype=bool)
        measured = np.asarray(claim.measure(columns), dtype=float)
        every &= holds
        share = float(holds.mean())
        ranked_on = (
            measured
            if claim.not_reached is None
            else np.where(np.isnan(measured), claim.not_reached, measured)
        )
        ranked = _ranking(experiment, settings, ranked_on)
        done.claims.append(
            {
                "figure": claim.figure,
                "statement": claim.statement,
                "quantity": claim.quantity,
                "paper_value": claim.paper_value,
                "verdict": verdict(bool(holds[0]), share),
                "holds_at_default": bool(holds[0]),
                "measured_at_default": _finite(measured[0]),
                "share": share,
                "share_of_completed": float(holds[completed].mean()) if completed.any() else 0.0,
                "space_size": size,
                "ranking": ranked,
                "region": _region(experiment, settings, holds, [r["choice"] for r in ranked[:2]]),
                "reproducing": _nearest_default(experiment, settings, holds),
            }
        )
    done.all_claims = {
        "share": float(every.mean()),
        "count": int(every.sum()),
        "space_size": size,
        "reproducing": _nearest_default(experiment, settings, every),
    }
    _draw_maps(done, grid)
    return done


def _draw_maps(done: Calibration, points: int) -> None:
    """Fills ``done.maps``: each quantitative claim over its two most influential continuous
    choices."""
    experiment = done.experiment
    plans = []
    for claim, entry in zip(experiment.claims, done.claims):
        # A map needs two continuous axes: the discrete choices are left to the ranking.
        continuous = [r["choice"] for r in entry["ranking"] if experiment.choice(r["choice"]).values is None]
        if claim.paper_value is None or len(continuous) < 2:
            continue
        x, y = (experiment.choice(name) for name in continuous[:2])
        plans.append((claim, x, y, *_map_settings(experiment, x, y, points)))
    if not plans:
        return
    # One evaluation for every map: the runs of one group of scenarios are swept together.
    merged = {c.name: np.concatenate([p[5][c.name] for p in plans]) for c in experiment.choices}
    columns = experiment.evaluate(merged)
    start = 0
    for claim, x, y, xs, ys, _ in plans:
        count = xs.size * ys.size
        part = {k: v[start : start + count] for k, v in columns.items()}
        start += count
        done.maps.append(
            {
                "statement": claim.statement,
                "quantity": claim.quantity,
                "paper_value": claim.paper_value,
                "x": x.name,
                "y": y.name,
                "x_values": xs,
                "y_values": ys,
                "z": np.asarray(claim.measure(part), dtype=float).reshape(ys.size, xs.size),
                "default": [x.default, y.default],
                "log": [x.log, y.log],
                "tolerance": claim.tolerance,
            }
        )


# --------------------------------------------------------------------------- verdicts of the figures


def judge_claims(figures: Sequence[FigureReport], calibrations: Sequence[Calibration]) -> None:
    """Gives every paper claim of ``figures`` its three-way verdict, in place: whether it holds
    under the figure's settings, and in which share of the space of the calibration that covers
    it (matched by figure and statement); a claim no calibration covers is judged at the
    settings alone (``space_size`` 1: :data:`HOLDS` or :data:`HOLDS_NOWHERE`)."""
    covered = {(c["figure"], c["statement"]): c for cal in calibrations for c in cal.claims}
    for figure in figures:
        for k, claim in enumerate(figure.claims):
            if claim.kind != "paper":
                continue
            found = covered.get((figure.name, claim.statement))
            if found is None:
                judged = replace(claim, verdict=verdict(claim.holds, float(claim.holds)), space_size=1)
            else:
                judged = replace(
                    claim,
                    verdict=verdict(claim.holds, found["share"]),
                    share=found["share"],
                    space_size=found["space_size"],
                    reproducing=found["reproducing"],
                )
            figure.claims[k] = judged
