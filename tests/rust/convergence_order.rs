//! RK4 is fourth order and Euler first order on the closed loop, measured against the matrix
//! exponential of a linear instance: direct MRAC with γ = 0 makes the loop linear,
//! ẋ_p = (A_p + eₙk₀ᵀ)x_p + eₙr, ẋ_m = A_m x_m + eₙr, and r(t) = sin t is generated exactly by
//! appending the oscillator (s, c)' = (c, −s) to the state.

use mmac::linalg::companion::companion_matrix;
use mmac::model::scenario::{AdaptiveLaw, Controller, Method, Plant, ReferenceModel, Scenario};
use mmac::model::signal::{Primitive, Signal};
use nalgebra::{DMatrix, DVector};

const T_FINAL: f64 = 2.0;
const THETA_P: [f64; 3] = [-2.0, 1.0, 0.5];
const THETA_M: [f64; 3] = [-6.0, -11.0, -6.0];
const K0: [f64; 3] = [-1.0, -2.0, -1.5];
const X0: [f64; 3] = [1.0, -0.5, 0.25];

fn scenario(dt: f64, method: Method) -> Scenario {
    let plant = Plant::new(
        THETA_P.iter().map(|&c| Signal::constant(c)).collect(),
        X0.to_vec(),
    );
    let reference = ReferenceModel {
        theta: THETA_M.to_vec(),
        q: None,
        x0: Some(vec![0.0; 3]),
    };
    let controller = Controller::Direct {
        k0: K0.to_vec(),
        gamma: 0.0,
        adaptive_law: AdaptiveLaw::default(),
    };
    let sine = Signal::term(
        1.0,
        Primitive::Sine {
            omega: 1.0,
            phase: 0.0,
        },
    );
    Scenario {
        dt,
        method,
        record_every: 1_000_000,
        ..Scenario::new(plant, reference, controller, sine, T_FINAL)
    }
}

/// x_p(T) and x_m(T) from the matrix exponential of the augmented linear system.
fn exact_final_state() -> Vec<f64> {
    let n = 3;
    let dim = 2 * n + 2;
    let mut m = DMatrix::<f64>::zeros(dim, dim);
    let mut closed = companion_matrix(&THETA_P);
    for j in 0..n {
        closed[(n - 1, j)] += K0[j];
    }
    m.view_mut((0, 0), (n, n)).copy_from(&closed);
    m.view_mut((n, n), (n, n))
        .copy_from(&companion_matrix(&THETA_M));
    let (s, c) = (2 * n, 2 * n + 1);
    m[(n - 1, s)] = 1.0; // eₙ r into the plant
    m[(2 * n - 1, s)] = 1.0; // eₙ r into the reference model
    m[(s, c)] = 1.0; // ṡ = c
    m[(c, s)] = -1.0; // ċ = −s
    let mut x0 = DVector::<f64>::zeros(dim);
    for j in 0..n {
        x0[j] = X0[j];
    }
    x0[c] = 1.0; // s(0) = sin 0 = 0, c(0) = cos 0 = 1
    let x_t = (m * T_FINAL).exp() * x0;
    x_t.as_slice()[..2 * n].to_vec()
}

fn final_error(dt: f64, method: Method) -> f64 {
    let run = mmac::engine::simulate::simulate(&scenario(dt, method)).expect("valid scenario");
    assert!(run.success());
    let k = run.trace.len() - 1;
    let numeric: Vec<f64> = run.trace.x_p[3 * k..3 * k + 3]
        .iter()
        .chain(&run.trace.x_m[3 * k..3 * k + 3])
        .copied()
        .collect();
    let exact = exact_final_state();
    numeric
        .iter()
        .zip(&exact)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

fn observed_order(coarse_dt: f64, method: Method) -> f64 {
    let coarse = final_error(coarse_dt, method);
    let fine = final_error(coarse_dt / 2.0, method);
    (coarse / fine).log2()
}

#[test]
fn rk4_converges_with_order_four() {
    for dt in [0.04, 0.02] {
        let order = observed_order(dt, Method::Rk4);
        assert!(
            (order - 4.0).abs() < 0.2,
            "dt = {dt}: observed order {order}"
        );
    }
}

#[test]
fn euler_converges_with_order_one() {
    let order = observed_order(0.002, Method::Euler);
    assert!((order - 1.0).abs() < 0.05, "observed order {order}");
}

#[test]
fn rk4_is_accurate_at_the_default_step() {
    let error = final_error(1e-3, Method::Rk4);
    assert!(error < 1e-12, "error {error:e} at dt = 1e-3");
}
