//! Conversion between the Python layer's plain specification and the core types.
//!
//! The one decoder of the specification, whose one schema on the Python side is
//! `python/mmac/_spec.py` (TypedDicts, and the encoder `_spec.encode`): dicts, lists, floats
//! and strings only (see `docs/architecture.md`). Every extraction failure becomes a
//! configuration error naming the dotted path of the offending field.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::engine::metrics::Metrics;
use crate::engine::simulate::{Simulation, Stats};
use crate::error::{Error, Result};
use crate::model::scenario::{
    Actuator, AdaptiveLaw, ArithmeticMode, Controller, Estimator, MeasurementNoise, Method,
    Modification, Plant, ReferenceModel, Scenario, SwitchingRule, Tuning,
};
use crate::model::signal::{Primitive, Signal};

/// A value of the specification together with its dotted path, for error messages.
pub(super) struct Node<'py> {
    pub(super) value: Bound<'py, PyAny>,
    pub(super) path: String,
}

impl<'py> Node<'py> {
    pub(super) fn root(value: &Bound<'py, PyAny>, path: &str) -> Self {
        Node {
            value: value.clone(),
            path: path.to_string(),
        }
    }

    fn child_path(&self, key: &str) -> String {
        if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.path)
        }
    }

    /// The entry `key` of a dict; `None` if it is absent or Python `None`.
    pub(super) fn optional(&self, key: &str) -> Result<Option<Node<'py>>> {
        let dict = self.value.cast::<PyDict>().map_err(|_| {
            Error::config(
                &self.path,
                format!("expected a mapping, got {}", type_name(&self.value)),
            )
        })?;
        let item = dict
            .get_item(key)
            .map_err(|e| Error::config(self.child_path(key), e.to_string()))?;
        Ok(item.filter(|v| !v.is_none()).map(|value| Node {
            value,
            path: self.child_path(key),
        }))
    }

    pub(super) fn get(&self, key: &str) -> Result<Node<'py>> {
        self.optional(key)?
            .ok_or_else(|| Error::config(self.child_path(key), "missing required field"))
    }

    /// The value as a `T`, or an error saying what was `expected` and what was given.
    fn extract<'a, T: FromPyObject<'a, 'py>>(&'a self, expected: &str) -> Result<T> {
        self.value.extract::<T>().map_err(|_| {
            let given = self
                .value
                .repr()
                .map(|r| r.to_string())
                .unwrap_or_else(|_| type_name(&self.value));
            let given = match given.char_indices().nth(80) {
                Some((cut, _)) => format!("{}…", &given[..cut]),
                None => given,
            };
            Error::config(&self.path, format!("expected {expected}, got {given}"))
        })
    }

    pub(super) fn f64(&self) -> Result<f64> {
        self.extract("a number")
    }

    pub(super) fn usize(&self) -> Result<usize> {
        self.extract("a non-negative integer")
    }

    pub(super) fn bool(&self) -> Result<bool> {
        self.extract("a bool")
    }

    pub(super) fn string(&self) -> Result<String> {
        self.extract("a string")
    }

    pub(super) fn items(&self) -> Result<Vec<Node<'py>>> {
        let list = self.value.cast::<PyList>().map_err(|_| {
            Error::config(
                &self.path,
                format!("expected a list, got {}", type_name(&self.value)),
            )
        })?;
        Ok(list
            .iter()
            .enumerate()
            .map(|(i, value)| Node {
                value,
                path: format!("{}[{i}]", self.path),
            })
            .collect())
    }

    pub(super) fn vec_f64(&self) -> Result<Vec<f64>> {
        self.items()?.iter().map(Node::f64).collect()
    }
}

fn type_name(value: &Bound<'_, PyAny>) -> String {
    value
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "an unknown type".to_string())
}

/// Reads a signal specification `{"offset": c, "terms": [{"coefficient", "kind", ...}]}`.
pub fn signal_from_spec(spec: &Bound<'_, PyAny>, path: &str) -> Result<Signal> {
    signal_from_node(&Node::root(spec, path))
}

pub(super) fn signal_from_node(node: &Node<'_>) -> Result<Signal> {
    let offset = node.get("offset")?.f64()?;
    let mut terms = Vec::new();
    for term in node.get("terms")?.items()? {
        let coefficient = term.get("coefficient")?.f64()?;
        terms.push((coefficient, primitive_from_node(&term)?));
    }
    Ok(Signal { offset, terms })
}

/// Reads a primitive specification `{"kind": ..., ...}` (a signal's term without its
/// coefficient, or a primitive built on its own).
pub fn primitive_from_spec(spec: &Bound<'_, PyAny>, path: &str) -> Result<Primitive> {
    primitive_from_node(&Node::root(spec, path))
}

fn primitive_from_node(term: &Node<'_>) -> Result<Primitive> {
    let kind = term.get("kind")?;
    Ok(match kind.string()?.as_str() {
        "sine" => Primitive::Sine {
            omega: term.get("omega")?.f64()?,
            phase: term.get("phase")?.f64()?,
        },
        "cosine" => Primitive::Cosine {
            omega: term.get("omega")?.f64()?,
            phase: term.get("phase")?.f64()?,
        },
        "square" => Primitive::Square {
            period: term.get("period")?.f64()?,
            phase: term.get("phase")?.f64()?,
        },
        "step" => Primitive::Step {
            t0: term.get("t0")?.f64()?,
        },
        "piecewise" => Primitive::Piecewise {
            times: term.get("times")?.vec_f64()?,
            values: term.get("values")?.vec_f64()?,
        },
        "table" => Primitive::Table {
            times: term.get("times")?.vec_f64()?,
            values: term.get("values")?.vec_f64()?,
        },
        other => {
            return Err(Error::config(
                kind.path,
                format!(
                    "expected one of sine, cosine, square, step, piecewise, table; got {other:?}"
                ),
            ))
        }
    })
}

/// Reads the scenario specification built by `mmac._spec.encode` (`ScenarioSpec`).
pub fn scenario_from_spec(spec: &Bound<'_, PyAny>) -> Result<Scenario> {
    let root = Node::root(spec, "");
    let plant = root.get("plant")?;
    let reference = root.get("reference")?;
    let controller = root.get("controller")?;
    Ok(Scenario {
        plant: Plant {
            theta: plant
                .get("theta")?
                .items()?
                .iter()
                .map(signal_from_node)
                .collect::<Result<_>>()?,
            x0: plant.get("x0")?.vec_f64()?,
            input_disturbance: plant
                .optional("input_disturbance")?
                .map(|d| signal_from_node(&d))
                .transpose()?,
            state_disturbance: plant
                .optional("state_disturbance")?
                .map(|d| -> Result<Vec<Signal>> {
                    d.items()?.iter().map(signal_from_node).collect()
                })
                .transpose()?,
            actuator: plant
                .optional("actuator")?
                .map(|a| actuator_from_node(&a))
                .transpose()?,
        },
        reference: reference_from_node(&reference)?,
        controller: controller_from_node(&controller)?,
        reference_input: signal_from_node(&root.get("reference_input")?)?,
        t_final: root.get("t_final")?.f64()?,
        dt: root.get("dt")?.f64()?,
        record_every: root.get("record_every")?.usize()?,
        method: method_from_node(&root.get("method")?)?,
        parameter_tolerance: root.get("parameter_tolerance")?.f64()?,
        tracking_tolerance: root.get("tracking_tolerance")?.f64()?,
        divergence_bound: root.get("divergence_bound")?.f64()?,
        accumulate_excitation: root.get("accumulate_excitation")?.bool()?,
        record_excitation: root.get("record_excitation")?.bool()?,
        measurement_noise: root
            .optional("measurement_noise")?
            .map(|noise| noise_from_node(&noise))
            .transpose()?,
        arithmetic: root
            .optional("arithmetic")?
            .map(|node| arithmetic_from_node(&node))
            .transpose()?
            .unwrap_or_default(),
    })
}

/// `"portable"` or `"fast"` (absent means portable, so that older specifications and their
/// stored sweeps' keys stay what they were).
pub(super) fn arithmetic_from_node(node: &Node<'_>) -> Result<ArithmeticMode> {
    choice(
        node,
        [
            ("portable", ArithmeticMode::Portable),
            ("fast", ArithmeticMode::Fast),
        ],
    )
}

/// A `NoiseSpec`: `{"std": [...], "seed": int}`.
pub(super) fn noise_from_node(noise: &Node<'_>) -> Result<MeasurementNoise> {
    Ok(MeasurementNoise {
        std: noise.get("std")?.vec_f64()?,
        seed: noise.get("seed")?.extract("an integer seed in [0, 2^64)")?,
    })
}

/// `"rk4"` or `"euler"`.
pub(super) fn method_from_node(node: &Node<'_>) -> Result<Method> {
    choice(node, [("rk4", Method::Rk4), ("euler", Method::Euler)])
}

/// The value named by the string at `node`, one of two.
fn choice<T: Copy>(node: &Node<'_>, [(a, first), (b, second)]: [(&str, T); 2]) -> Result<T> {
    match node.string()?.as_str() {
        name if name == a => Ok(first),
        name if name == b => Ok(second),
        other => Err(Error::config(
            &node.path,
            format!("expected {a:?} or {b:?}, got {other:?}"),
        )),
    }
}

/// Reads a reference model specification `{"theta", "q", "x0"}` found at `path`.
pub fn reference_from_spec(spec: &Bound<'_, PyAny>, path: &str) -> Result<ReferenceModel> {
    reference_from_node(&Node::root(spec, path))
}

fn reference_from_node(node: &Node<'_>) -> Result<ReferenceModel> {
    Ok(ReferenceModel {
        theta: node.get("theta")?.vec_f64()?,
        q: node
            .optional("q")?
            .map(|q| -> Result<Vec<Vec<f64>>> { q.items()?.iter().map(Node::vec_f64).collect() })
            .transpose()?,
        x0: node.optional("x0")?.map(|x| x.vec_f64()).transpose()?,
    })
}

fn actuator_from_node(node: &Node<'_>) -> Result<Actuator> {
    let kind = node.get("kind")?;
    match kind.string()?.as_str() {
        "first_order" => Ok(Actuator::FirstOrder {
            time_constant: node.get("time_constant")?.f64()?,
        }),
        "second_order" => Ok(Actuator::SecondOrder {
            natural_frequency: node.get("natural_frequency")?.f64()?,
            damping: node.get("damping")?.f64()?,
        }),
        other => Err(Error::config(
            kind.path,
            format!("expected \"first_order\" or \"second_order\", got {other:?}"),
        )),
    }
}

fn adaptive_law_from_node(node: &Node<'_>) -> Result<AdaptiveLaw> {
    let modification = match node.optional("modification")? {
        None => Modification::None,
        Some(m) => {
            let kind = m.get("kind")?;
            match kind.string()?.as_str() {
                "sigma" => Modification::Sigma {
                    sigma: m.get("sigma")?.f64()?,
                },
                "e" => Modification::E {
                    sigma: m.get("sigma")?.f64()?,
                },
                "projection" => Modification::Projection {
                    lower: m.get("lower")?.vec_f64()?,
                    upper: m.get("upper")?.vec_f64()?,
                },
                "dead_zone" => Modification::DeadZone {
                    width: m.get("width")?.f64()?,
                },
                other => {
                    return Err(Error::config(
                        kind.path,
                        format!("expected one of sigma, e, projection, dead_zone; got {other:?}"),
                    ))
                }
            }
        }
    };
    Ok(AdaptiveLaw {
        modification,
        normalized: node.get("normalized")?.bool()?,
    })
}

fn controller_from_node(node: &Node<'_>) -> Result<Controller> {
    let kind = node.get("kind")?;
    // The robust law belongs to the controller; absent, it is the plain gradient law.
    let adaptive_law = node
        .optional("adaptive_law")?
        .map(|law| adaptive_law_from_node(&law))
        .transpose()?
        .unwrap_or_default();
    match kind.string()?.as_str() {
        "direct" => Ok(Controller::Direct {
            k0: node.get("k0")?.vec_f64()?,
            gamma: node.get("gamma")?.f64()?,
            adaptive_law,
        }),
        "indirect" => Ok(Controller::Indirect {
            theta0: node.get("theta0")?.vec_f64()?,
            gamma: node.get("gamma")?.f64()?,
            adaptive_law,
        }),
        "second_level" => {
            let (models, adaptive) = bank_from_node(node)?;
            Ok(Controller::SecondLevel {
            models,
            adaptive,
            gamma: node.get("gamma")?.f64()?,
            adaptive_law,
            alpha_gain: node.get("alpha_gain")?.f64()?,
            alpha0: node.optional("alpha0")?.map(|a| a.vec_f64()).transpose()?,
            estimator: estimator_from_node(&node.get("estimator")?)?,
            simplex_constraint: node.get("simplex_constraint")?.bool()?,
        })
        }
        "switching" => {
            let (models, adaptive) = bank_from_node(node)?;
            Ok(Controller::Switching {
            models,
            adaptive,
            gamma: node.get("gamma")?.f64()?,
            adaptive_law,
            rule: SwitchingRule {
            c1: node.get("c1")?.f64()?,
            c2: node.get("c2")?.f64()?,
            forgetting: node.get("forgetting")?.f64()?,
            hysteresis: node.get("hysteresis")?.f64()?,
            dwell_time: node.get("dwell_time")?.f64()?,
            initial_model: node.get("initial_model")?.usize()?,
            tuning: {
                let tuning = node.get("tuning")?;
                match tuning.string()?.as_str() {
                    "active" => Tuning::Active,
                    "all" => Tuning::All,
                    other => {
                        return Err(Error::config(
                            tuning.path,
                            format!("expected \"active\" or \"all\", got {other:?}"),
                        ))
                    }
                }
            },
            },
        })
        }
        other => Err(Error::config(
            kind.path,
            format!(
                "expected \"direct\", \"indirect\", \"second_level\" or \"switching\", got {other:?}"
            ),
        )),
    }
}

/// A bank's model rows (`models`, shape (N, n)) and adaptive flags (`adaptive`, shape (N,)).
fn bank_from_node(node: &Node<'_>) -> Result<(Vec<Vec<f64>>, Vec<bool>)> {
    let models = node
        .get("models")?
        .items()?
        .iter()
        .map(Node::vec_f64)
        .collect::<Result<_>>()?;
    let adaptive = node
        .get("adaptive")?
        .items()?
        .iter()
        .map(Node::bool)
        .collect::<Result<_>>()?;
    Ok((models, adaptive))
}

pub(super) fn estimator_from_node(node: &Node<'_>) -> Result<Estimator> {
    let kind = node.get("kind")?;
    match kind.string()?.as_str() {
        "differential" => Ok(Estimator::Differential),
        "algebraic" => Ok(Estimator::Algebraic {
            at: node.get("at")?.vec_f64()?,
            every_step: node.get("every_step")?.bool()?,
            min_singular: node.get("min_singular")?.f64()?,
            pair_spacing: node
                .optional("pair_spacing")?
                .map(|d| d.f64())
                .transpose()?,
            sigma: node
                .optional("sigma")?
                .map(|d| d.f64())
                .transpose()?
                .unwrap_or(0.0),
        }),
        "forgetting" => Ok(Estimator::Forgetting {
            sigma: node.get("sigma")?.f64()?,
        }),
        other => Err(Error::config(
            kind.path,
            format!("expected \"differential\", \"algebraic\" or \"forgetting\", got {other:?}"),
        )),
    }
}

/// Moves a finished simulation into a dict of numpy arrays (time-first shapes).
pub fn simulation_to_dict(py: Python<'_>, simulation: Simulation) -> PyResult<Bound<'_, PyDict>> {
    let (success, message) = (simulation.success(), simulation.message());
    let Simulation {
        n,
        n_models,
        trace,
        metrics: m,
        stats: run_stats,
        failure,
        log,
        excitation_gram,
        switches,
    } = simulation;
    let records = trace.time.len();
    let out = PyDict::new(py);
    let matrix = |values: Vec<f64>, columns: usize| {
        PyArray1::from_vec(py, values).reshape([records, columns])
    };
    out.set_item("time", PyArray1::from_vec(py, trace.time))?;
    out.set_item("x_p", matrix(trace.x_p, n)?)?;
    out.set_item("x_m", matrix(trace.x_m, n)?)?;
    out.set_item("theta_hat", matrix(trace.theta_hat, n)?)?;
    out.set_item("theta_p", matrix(trace.theta_p, n)?)?;
    out.set_item("u", PyArray1::from_vec(py, trace.u))?;
    if n_models > 0 {
        out.set_item("alpha", matrix(trace.alpha, n_models)?)?;
        out.set_item(
            "theta_models",
            PyArray1::from_vec(py, trace.theta_models).reshape([records, n_models, n])?,
        )?;
    } else {
        out.set_item("alpha", py.None())?;
        out.set_item("theta_models", py.None())?;
    }
    if trace.e_matrix_min_singular.is_empty() {
        out.set_item("e_matrix_min_singular", py.None())?;
    } else {
        out.set_item(
            "e_matrix_min_singular",
            PyArray1::from_vec(py, trace.e_matrix_min_singular),
        )?;
    }
    if trace.active_model.is_empty() {
        out.set_item("active_model", py.None())?;
    } else {
        out.set_item("active_model", PyArray1::from_vec(py, trace.active_model))?;
    }
    if trace.k.is_empty() {
        out.set_item("k", py.None())?;
    } else {
        out.set_item("k", matrix(trace.k, n)?)?;
    }
    write_status(&out, &m, &run_stats, (success, &message, failure.as_ref()))?;
    out.set_item("log", log)?;
    out.set_item("switches", switches)?;
    match excitation_gram {
        Some(values) => {
            let size = n_models - 1;
            out.set_item(
                "excitation_gram",
                PyArray1::from_vec(py, values).reshape([size, size])?,
            )?;
        }
        None => out.set_item("excitation_gram", py.None())?,
    }
    Ok(out)
}

/// Writes what every run's dict has besides its record: `metrics` (the names of
/// [`Metrics::NAMES`]), `stats`, `success`, `message` and `failure` (`{time, part, value}` of
/// a divergence, else None).
pub(super) fn write_status(
    out: &Bound<'_, PyDict>,
    metrics: &Metrics,
    stats: &Stats,
    (success, message, failure): (bool, &str, Option<&Error>),
) -> PyResult<()> {
    let py = out.py();
    let values = PyDict::new(py);
    for (name, value) in Metrics::NAMES.into_iter().zip(metrics.values()) {
        values.set_item(name, value)?;
    }
    out.set_item("metrics", values)?;
    let counts = PyDict::new(py);
    counts.set_item("steps", stats.steps)?;
    counts.set_item("rhs_evaluations", stats.rhs_evaluations)?;
    counts.set_item("wall_time", stats.wall_time)?;
    out.set_item("stats", counts)?;
    out.set_item("success", success)?;
    out.set_item("message", message)?;
    match failure {
        Some(Error::Integration {
            time, part, value, ..
        }) => {
            let failure = PyDict::new(py);
            failure.set_item("time", time)?;
            failure.set_item("part", part)?;
            failure.set_item("value", value)?;
            out.set_item("failure", failure)?;
        }
        _ => out.set_item("failure", py.None())?,
    }
    Ok(())
}
