//! The core's scenario written back as the specification `convert.rs` reads (the same schema,
//! `python/mmac/_spec.py`): what a sweep's run `i` is, after the core applied its overrides,
//! handed to Python to rebuild that run's `mmac.Scenario`.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::model::scenario::{
    Actuator, AdaptiveLaw, ArithmeticMode, Controller, Estimator, Method, Modification, Plant,
    ReferenceModel, Scenario, Tuning,
};
use crate::model::signal::{Primitive, Signal};

type Dict<'py> = Bound<'py, PyDict>;

fn signal<'py>(py: Python<'py>, signal: &Signal) -> PyResult<Dict<'py>> {
    let out = PyDict::new(py);
    out.set_item("offset", signal.offset)?;
    let terms = PyList::empty(py);
    for (coefficient, primitive) in &signal.terms {
        let term = PyDict::new(py);
        term.set_item("coefficient", *coefficient)?;
        match primitive {
            Primitive::Sine { omega, phase } | Primitive::Cosine { omega, phase } => {
                let kind = if matches!(primitive, Primitive::Sine { .. }) {
                    "sine"
                } else {
                    "cosine"
                };
                term.set_item("kind", kind)?;
                term.set_item("omega", *omega)?;
                term.set_item("phase", *phase)?;
            }
            Primitive::Square { period, phase } => {
                term.set_item("kind", "square")?;
                term.set_item("period", *period)?;
                term.set_item("phase", *phase)?;
            }
            Primitive::Step { t0 } => {
                term.set_item("kind", "step")?;
                term.set_item("t0", *t0)?;
            }
            Primitive::Piecewise { times, values } | Primitive::Table { times, values } => {
                let kind = if matches!(primitive, Primitive::Piecewise { .. }) {
                    "piecewise"
                } else {
                    "table"
                };
                term.set_item("kind", kind)?;
                term.set_item("times", times)?;
                term.set_item("values", values)?;
            }
        }
        terms.append(term)?;
    }
    out.set_item("terms", terms)?;
    Ok(out)
}

fn signals<'py>(py: Python<'py>, all: &[Signal]) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for s in all {
        list.append(signal(py, s)?)?;
    }
    Ok(list)
}

fn plant<'py>(py: Python<'py>, plant: &Plant) -> PyResult<Dict<'py>> {
    let out = PyDict::new(py);
    out.set_item("theta", signals(py, &plant.theta)?)?;
    out.set_item("x0", &plant.x0)?;
    match &plant.input_disturbance {
        Some(d) => out.set_item("input_disturbance", signal(py, d)?)?,
        None => out.set_item("input_disturbance", py.None())?,
    }
    match &plant.state_disturbance {
        Some(d) => out.set_item("state_disturbance", signals(py, d)?)?,
        None => out.set_item("state_disturbance", py.None())?,
    }
    let actuator = match &plant.actuator {
        None => None,
        Some(Actuator::FirstOrder { time_constant }) => {
            let a = PyDict::new(py);
            a.set_item("kind", "first_order")?;
            a.set_item("time_constant", *time_constant)?;
            Some(a)
        }
        Some(Actuator::SecondOrder {
            natural_frequency,
            damping,
        }) => {
            let a = PyDict::new(py);
            a.set_item("kind", "second_order")?;
            a.set_item("natural_frequency", *natural_frequency)?;
            a.set_item("damping", *damping)?;
            Some(a)
        }
    };
    out.set_item("actuator", actuator)?;
    Ok(out)
}

fn reference<'py>(py: Python<'py>, reference: &ReferenceModel) -> PyResult<Dict<'py>> {
    let out = PyDict::new(py);
    out.set_item("theta", &reference.theta)?;
    out.set_item("q", &reference.q)?;
    out.set_item("x0", &reference.x0)?;
    Ok(out)
}

fn law<'py>(py: Python<'py>, law: &AdaptiveLaw) -> PyResult<Dict<'py>> {
    let out = PyDict::new(py);
    let modification = PyDict::new(py);
    match &law.modification {
        Modification::None => {}
        Modification::Sigma { sigma } | Modification::E { sigma } => {
            let kind = if matches!(law.modification, Modification::Sigma { .. }) {
                "sigma"
            } else {
                "e"
            };
            modification.set_item("kind", kind)?;
            modification.set_item("sigma", *sigma)?;
        }
        Modification::Projection { lower, upper } => {
            modification.set_item("kind", "projection")?;
            modification.set_item("lower", lower)?;
            modification.set_item("upper", upper)?;
        }
        Modification::DeadZone { width } => {
            modification.set_item("kind", "dead_zone")?;
            modification.set_item("width", *width)?;
        }
    }
    if law.modification == Modification::None {
        out.set_item("modification", py.None())?;
    } else {
        out.set_item("modification", modification)?;
    }
    out.set_item("normalized", law.normalized)?;
    Ok(out)
}

fn estimator<'py>(py: Python<'py>, estimator: &Estimator) -> PyResult<Dict<'py>> {
    let out = PyDict::new(py);
    match estimator {
        Estimator::Differential => out.set_item("kind", "differential")?,
        Estimator::Algebraic {
            at,
            every_step,
            min_singular,
            pair_spacing,
            sigma,
        } => {
            out.set_item("kind", "algebraic")?;
            out.set_item("sigma", *sigma)?;
            out.set_item("at", at)?;
            out.set_item("every_step", *every_step)?;
            out.set_item("min_singular", *min_singular)?;
            out.set_item("pair_spacing", *pair_spacing)?;
        }
        Estimator::Forgetting { sigma } => {
            out.set_item("kind", "forgetting")?;
            out.set_item("sigma", *sigma)?;
        }
    }
    Ok(out)
}

fn controller<'py>(py: Python<'py>, controller: &Controller) -> PyResult<Dict<'py>> {
    let out = PyDict::new(py);
    out.set_item("adaptive_law", law(py, controller.adaptive_law())?)?;
    match controller {
        Controller::Direct { k0, gamma, .. } => {
            out.set_item("kind", "direct")?;
            out.set_item("k0", k0)?;
            out.set_item("gamma", *gamma)?;
        }
        Controller::Indirect { theta0, gamma, .. } => {
            out.set_item("kind", "indirect")?;
            out.set_item("theta0", theta0)?;
            out.set_item("gamma", *gamma)?;
        }
        Controller::SecondLevel {
            models,
            adaptive,
            gamma,
            alpha_gain,
            alpha0,
            estimator: how,
            simplex_constraint,
            ..
        } => {
            out.set_item("kind", "second_level")?;
            out.set_item("models", models)?;
            out.set_item("adaptive", adaptive)?;
            out.set_item("gamma", *gamma)?;
            out.set_item("alpha_gain", *alpha_gain)?;
            out.set_item("alpha0", alpha0)?;
            out.set_item("estimator", estimator(py, how)?)?;
            out.set_item("simplex_constraint", *simplex_constraint)?;
        }
        Controller::Switching {
            models,
            adaptive,
            gamma,
            rule,
            ..
        } => {
            out.set_item("kind", "switching")?;
            out.set_item("models", models)?;
            out.set_item("adaptive", adaptive)?;
            out.set_item("gamma", *gamma)?;
            out.set_item("c1", rule.c1)?;
            out.set_item("c2", rule.c2)?;
            out.set_item("forgetting", rule.forgetting)?;
            out.set_item("hysteresis", rule.hysteresis)?;
            out.set_item("dwell_time", rule.dwell_time)?;
            out.set_item("initial_model", rule.initial_model)?;
            let tuning = match rule.tuning {
                Tuning::Active => "active",
                Tuning::All => "all",
            };
            out.set_item("tuning", tuning)?;
        }
    }
    Ok(out)
}

/// The specification of `scenario` (a `ScenarioSpec`).
pub fn scenario_to_spec<'py>(py: Python<'py>, scenario: &Scenario) -> PyResult<Dict<'py>> {
    let out = PyDict::new(py);
    out.set_item("plant", plant(py, &scenario.plant)?)?;
    out.set_item("reference", reference(py, &scenario.reference)?)?;
    out.set_item("controller", controller(py, &scenario.controller)?)?;
    out.set_item("reference_input", signal(py, &scenario.reference_input)?)?;
    out.set_item("t_final", scenario.t_final)?;
    out.set_item("dt", scenario.dt)?;
    out.set_item("record_every", scenario.record_every)?;
    let method = match scenario.method {
        Method::Rk4 => "rk4",
        Method::Euler => "euler",
    };
    out.set_item("method", method)?;
    out.set_item("parameter_tolerance", scenario.parameter_tolerance)?;
    out.set_item("tracking_tolerance", scenario.tracking_tolerance)?;
    out.set_item("divergence_bound", scenario.divergence_bound)?;
    out.set_item("accumulate_excitation", scenario.accumulate_excitation)?;
    out.set_item("record_excitation", scenario.record_excitation)?;
    match &scenario.measurement_noise {
        Some(noise) => {
            let n = PyDict::new(py);
            n.set_item("std", &noise.std)?;
            n.set_item("seed", noise.seed)?;
            out.set_item("measurement_noise", n)?;
        }
        None => out.set_item("measurement_noise", py.None())?,
    }
    // Written only when fast, as `mmac._spec` does: portable is the absent default.
    if scenario.arithmetic == ArithmeticMode::Fast {
        out.set_item("arithmetic", "fast")?;
    }
    Ok(out)
}
