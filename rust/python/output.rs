//! The input-output family's specification (`"family": "output"`, `OutputScenarioSpec` in
//! `python/mmac/_spec.py`) read into an [`OutputScenario`], and its simulation written back as
//! a dict of numpy arrays.

use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::convert::{
    arithmetic_from_node, estimator_from_node, method_from_node, noise_from_node, signal_from_node,
    write_status, Node,
};
use crate::engine::output_loop::OutputSimulation;
use crate::error::{Error, Result};
use crate::model::scenario::{ArithmeticMode, Estimator};
use crate::model::signal::Signal;
use crate::model::transfer::{OutputBank, OutputScenario, TransferPlant, TransferReference};

/// Whether a specification is of the input-output family.
pub fn is_output_spec(spec: &Bound<'_, PyAny>) -> Result<bool> {
    let root = Node::root(spec, "");
    Ok(match root.optional("family")? {
        Some(family) => family.string()? == "output",
        None => false,
    })
}

fn signals(node: &Node<'_>) -> Result<Vec<Signal>> {
    node.items()?.iter().map(signal_from_node).collect()
}

fn transfer_function(node: &Node<'_>) -> Result<(Vec<f64>, Vec<f64>)> {
    Ok((
        node.get("numerator")?.vec_f64()?,
        node.get("denominator")?.vec_f64()?,
    ))
}

fn bank_from_node(node: &Node<'_>) -> Result<OutputBank> {
    let kind = node.get("kind")?;
    let first_level = match kind.string()?.as_str() {
        "output_indirect" => true,
        "output_second_level" => false,
        other => {
            return Err(Error::config(
                kind.path,
                format!("expected \"output_indirect\" or \"output_second_level\", got {other:?}"),
            ))
        }
    };
    let optional_vector = |key: &str| -> Result<Option<Vec<f64>>> {
        node.optional(key)?.map(|v| v.vec_f64()).transpose()
    };
    let models = node
        .get("models")?
        .items()?
        .iter()
        .map(transfer_function)
        .collect::<Result<_>>()?;
    Ok(OutputBank {
        models,
        adaptive: node
            .get("adaptive")?
            .items()?
            .iter()
            .map(Node::bool)
            .collect::<Result<_>>()?,
        gamma: node.get("gamma")?.f64()?,
        alpha_gain: node.get("alpha_gain")?.f64()?,
        alpha0: optional_vector("alpha0")?,
        estimator: match node.optional("estimator")? {
            Some(estimator) => estimator_from_node(&estimator)?,
            None => Estimator::Differential,
        },
        filter: optional_vector("filter")?,
        control: node.get("control")?.bool()?,
        min_gain: node.optional("min_gain")?.map(|v| v.f64()).transpose()?,
        control_filter: optional_vector("control_filter")?,
        leakage: node.get("leakage")?.f64()?,
        first_level,
    })
}

/// Reads an `OutputScenarioSpec`.
pub fn output_scenario_from_spec(spec: &Bound<'_, PyAny>) -> Result<OutputScenario> {
    let root = Node::root(spec, "");
    let plant = root.get("plant")?;
    Ok(OutputScenario {
        plant: TransferPlant {
            numerator: signals(&plant.get("numerator")?)?,
            denominator: signals(&plant.get("denominator")?)?,
            x0: plant.optional("x0")?.map(|v| v.vec_f64()).transpose()?,
            input_disturbance: plant
                .optional("input_disturbance")?
                .map(|d| signal_from_node(&d))
                .transpose()?,
        },
        reference: root
            .optional("reference")?
            .map(|r| -> Result<TransferReference> {
                let (numerator, denominator) = transfer_function(&r)?;
                Ok(TransferReference {
                    numerator,
                    denominator,
                })
            })
            .transpose()?,
        controller: bank_from_node(&root.get("controller")?)?,
        reference_input: signal_from_node(&root.get("reference_input")?)?,
        t_final: root.get("t_final")?.f64()?,
        dt: root.get("dt")?.f64()?,
        record_every: root.get("record_every")?.usize()?,
        method: method_from_node(&root.get("method")?)?,
        parameter_tolerance: root.get("parameter_tolerance")?.f64()?,
        tracking_tolerance: root.get("tracking_tolerance")?.f64()?,
        divergence_bound: root.get("divergence_bound")?.f64()?,
        measurement_noise: root
            .optional("measurement_noise")?
            .map(|noise| noise_from_node(&noise))
            .transpose()?,
    })
    .and_then(|scenario| {
        // The input-output loop computes portably only (so far).
        match root.optional("arithmetic")? {
            Some(node) if arithmetic_from_node(&node)? == ArithmeticMode::Fast => {
                Err(Error::config(
                    &node.path,
                    "input-output scenarios compute in portable arithmetic only (so far); \
                     use \"portable\"",
                ))
            }
            _ => Ok(scenario),
        }
    })
}

/// Moves a finished input-output simulation into a dict of numpy arrays (time-first).
pub fn output_simulation_to_dict(
    py: Python<'_>,
    simulation: OutputSimulation,
) -> PyResult<Bound<'_, PyDict>> {
    let (success, message) = (simulation.success(), simulation.message());
    let OutputSimulation {
        n,
        m,
        n_models,
        control,
        trace,
        metrics: values,
        stats: run_stats,
        failure,
        log,
    } = simulation;
    let records = trace.time.len();
    let out = PyDict::new(py);
    let matrix = |values: Vec<f64>, columns: usize| {
        PyArray1::from_vec(py, values).reshape([records, columns])
    };
    let optional = |values: Vec<f64>| -> PyResult<Py<PyAny>> {
        Ok(if control {
            PyArray1::from_vec(py, values).into_any().unbind()
        } else {
            py.None()
        })
    };
    let output_error: Vec<f64> = trace.y.iter().zip(&trace.y_m).map(|(y, m)| y - m).collect();
    out.set_item("time", PyArray1::from_vec(py, trace.time))?;
    out.set_item("x_p", matrix(trace.x_p, n)?)?;
    out.set_item("y", PyArray1::from_vec(py, trace.y))?;
    out.set_item("y_m", optional(trace.y_m)?)?;
    out.set_item("output_error", optional(output_error)?)?;
    out.set_item("u", PyArray1::from_vec(py, trace.u))?;
    out.set_item(
        "prediction_error",
        PyArray1::from_vec(py, trace.prediction_error),
    )?;
    out.set_item("alpha", matrix(trace.alpha, n_models)?)?;
    out.set_item("theta_hat", matrix(trace.theta_hat, 2 * n)?)?;
    out.set_item(
        "theta_models",
        PyArray1::from_vec(py, trace.theta_models).reshape([records, n_models, 2 * n])?,
    )?;
    out.set_item(
        "identified_numerator",
        matrix(trace.identified_numerator, m + 1)?,
    )?;
    out.set_item(
        "identified_denominator",
        matrix(trace.identified_denominator, n + 1)?,
    )?;
    out.set_item("plant_numerator", matrix(trace.plant_numerator, m + 1)?)?;
    out.set_item("plant_denominator", matrix(trace.plant_denominator, n + 1)?)?;
    write_status(
        &out,
        &values,
        &run_stats,
        (success, &message, failure.as_ref()),
    )?;
    out.set_item("log", log)?;
    Ok(out)
}
