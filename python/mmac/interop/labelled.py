"""Results as labelled arrays: xarray ``Dataset`` objects (``pip install xarray``) that keep the
names, dimensions and units the arrays have in mmac and round-trip through netCDF.

Dimensions: ``time`` (recorded times, s), ``state`` (components of x_p and x_m), ``parameter``
(components of theta), ``model`` (the models of a bank), ``run`` (a sweep's runs) and
``method`` (a comparison's sweeps). Booleans are stored as int8 flags with a ``flag_values``
attribute (netCDF has no boolean), and each variable says its units where it has them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..errors import ConfigurationError

if TYPE_CHECKING:  # pragma: no cover
    from ..result import Result
    from ..sweep.result import AnySweep, Comparison

__all__ = ["comparison_dataset", "result_dataset", "sweep_dataset"]

#: Units of a result's arrays ("1": dimensionless, as CF conventions write it).
UNITS = {
    "time": "s",
    "x_p": "state units",
    "x_m": "state units",
    "theta_hat": "1/s^(n-j)",
    "theta_p": "1/s^(n-j)",
    "theta_models": "1/s^(n-j)",
    "u": "input units",
    "alpha": "1",
    "k": "1/s^(n-j)",
    "e_matrix_min_singular": "state units",
    "ise": "state units^2 s",
    "max_tracking_error": "state units",
    "final_tracking_error": "state units",
    "final_parameter_error": "1/s^(n-j)",
    "parameter_convergence_time": "s",
    "tracking_convergence_time": "s",
    "failure_time": "s",
    "wall_time": "s",
}

#: The dimensions of one run's value of each sweep field, by the field's shape.
_FIELD_DIMS = {"()": (), "(n,)": ("parameter",), "(N,)": ("model",), "(N, n)": ("model", "parameter")}
_STATE_FIELDS = ("plant.x0", "reference.x0")


def require_xarray() -> Any:
    try:
        import xarray
    except ImportError:
        raise ConfigurationError("to_xarray needs xarray: pip install xarray (or mmac[xarray])") from None
    return xarray


def _flag(values: Any) -> Tuple[np.ndarray, Dict[str, Any]]:
    """A boolean array as netCDF stores it: int8 with its meaning."""
    return np.asarray(values, dtype=np.int8), {"flag_values": [0, 1], "flag_meanings": "false true"}


def _attrs(name: str, description: str) -> Dict[str, Any]:
    attrs = {"long_name": description}
    if name in UNITS:
        attrs["units"] = UNITS[name]
    return attrs


def result_dataset(result: Result) -> Any:
    """:meth:`mmac.Result.to_xarray`."""
    xr = require_xarray()
    n = result.x_p.shape[1]
    variables: Dict[str, Any] = {
        "x_p": (("time", "state"), result.x_p, _attrs("x_p", "plant state")),
        "x_m": (("time", "state"), result.x_m, _attrs("x_m", "reference model state")),
        "theta_hat": (("time", "parameter"), result.theta_hat, _attrs("theta_hat", "plant estimate")),
        "theta_p": (("time", "parameter"), result.theta_p, _attrs("theta_p", "true plant parameters")),
        "u": (("time",), result.u, _attrs("u", "control input")),
    }
    optional = {
        "alpha": (("time", "model"), "model weights"),
        "theta_models": (("time", "model", "parameter"), "model parameters"),
        "k": (("time", "parameter"), "direct MRAC gains"),
        "e_matrix_min_singular": (("time",), "smallest singular value of E"),
        "active_model": (("time",), "model in use"),
    }
    for name, (dims, description) in optional.items():
        values = getattr(result, name)
        if values is not None:
            variables[name] = (dims, np.asarray(values), _attrs(name, description))
    coords: Dict[str, Any] = {
        "time": ("time", result.time, _attrs("time", "time")),
        "state": ("state", np.arange(n)),
        "parameter": ("parameter", np.arange(n)),
    }
    if result.alpha is not None:
        coords["model"] = ("model", np.arange(result.alpha.shape[1]))
    attrs: Dict[str, Any] = {
        "title": f"mmac run: {type(result.scenario.controller).__name__}",
        "controller": type(result.scenario.controller).__name__,
        "success": int(result.success),
        "message": result.message,
        "backend": result.stats.backend,
        "steps": result.stats.steps,
        "dt": result.scenario.dt,
    }
    attrs.update({f"metrics.{k}": v for k, v in result.metrics.to_dict().items()})
    return xr.Dataset(variables, coords=coords, attrs=attrs)


def _input_dims(name: str, values: np.ndarray) -> Tuple[str, ...]:
    from ..sweep.runner import SWEEP_FIELDS

    if name in _STATE_FIELDS:
        return ("run", "state")
    extra = _FIELD_DIMS.get(SWEEP_FIELDS.get(name, ""), None)
    if extra is None or len(extra) != values.ndim - 1:  # seeds, or an unknown field
        extra = tuple(f"{name}_dim{i}" for i in range(values.ndim - 1))
    return ("run", *extra)


def sweep_dataset(sweep: AnySweep, inputs: Mapping[str, np.ndarray]) -> Any:
    """:meth:`mmac.SweepResult.to_xarray`: per-run variables on ``run``, the varied inputs
    (``sweep``'s, shape (R, ...) each) as coordinates."""
    xr = require_xarray()
    from ..sweep.result import METRIC_NAMES

    columns = {name: np.asarray(sweep.metrics[name]) for name in METRIC_NAMES}
    success, flag = _flag(sweep.success)
    variables: Dict[str, Any] = {
        name: (("run",), values, _attrs(name, name.replace("_", " "))) for name, values in columns.items()
    }
    variables["success"] = (("run",), success, {"long_name": "run completed", **flag})
    frame = sweep.to_pandas(["message", "failure_time", "steps", "wall_time"])
    variables["message"] = (("run",), frame["message"].to_numpy(dtype=str), {"long_name": "outcome"})
    described = {"failure_time": "failure time", "wall_time": "loop wall time"}
    for name, description in described.items():
        variables[name] = (("run",), frame[name].to_numpy(dtype=float), _attrs(name, description))
    # netCDF-3 has no 64-bit integers: int32 (beyond 2^31 steps, float).
    steps = frame["steps"].to_numpy(dtype=np.int64)
    kind = np.int32 if steps.max(initial=0) < 2**31 else np.float64
    variables["steps"] = (("run",), steps.astype(kind), {"long_name": "steps taken"})
    coords: Dict[str, Any] = {"run": ("run", np.arange(len(sweep)))}
    for name, values in inputs.items():
        array = np.asarray(values)
        if array.dtype == np.uint64:  # noise seeds: netCDF-3 has no 64-bit integers
            array = array.astype(str)
        coords[name] = (_input_dims(name, array), array, {"long_name": f"varied input {name}"})
    return xr.Dataset(
        variables, coords=coords, attrs={"title": f"mmac sweep: {sweep.label}", "label": sweep.label}
    )


def comparison_dataset(comparison: Comparison, methods: Optional[Sequence[str]] = None) -> Any:
    """:meth:`mmac.Comparison.to_xarray`: the sweeps stacked on ``method``."""
    xr = require_xarray()
    names = list(methods) if methods is not None else list(comparison.results)
    datasets = [comparison.results[name].to_xarray() for name in names]
    stacked = xr.concat(datasets, dim="method", coords="minimal", compat="override", combine_attrs="drop")
    stacked = stacked.assign_coords(method=("method", np.array(names, dtype=str)))
    stacked.attrs["title"] = "mmac comparison: " + ", ".join(names)
    return stacked
