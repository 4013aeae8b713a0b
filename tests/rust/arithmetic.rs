//! The fast arithmetic (fused multiply-add) against the portable one: they differ by rounding
//! only, which a stable closed loop keeps small, and where the CPU has FMA they do differ (so
//! the fast mode is really in use). Bit identity of each mode across the single-run loop, the
//! ensemble kernel and the instruction sets is tested in `ensemble.rs`.

use mmac::engine::arithmetic::fused_available;
use mmac::engine::isa::isa;
use mmac::engine::simulate::{run_prepared, Simulation};
use mmac::model::paper::{example1, example1_second_level};
use mmac::model::scenario::{ArithmeticMode, Controller, Scenario};
use mmac::model::signal::Signal;

fn both(scenario: &Scenario) -> (Simulation, Simulation) {
    let run = |arithmetic| {
        let scenario = Scenario {
            arithmetic,
            ..scenario.clone()
        };
        let simulation = run_prepared(&scenario.prepare().expect("valid scenario"));
        assert!(simulation.success(), "{}", simulation.message());
        simulation
    };
    (run(ArithmeticMode::Portable), run(ArithmeticMode::Fast))
}

/// max_k |a_k − b_k| / max(max_k |a_k|, 1e-300), and whether any bit differs.
fn relative_gap(a: &[f64], b: &[f64]) -> (f64, bool) {
    assert_eq!(a.len(), b.len());
    let scale = a.iter().fold(0.0_f64, |m, v| m.max(v.abs())).max(1e-300);
    let gap = a
        .iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()));
    (
        gap / scale,
        a.iter().zip(b).any(|(x, y)| x.to_bits() != y.to_bits()),
    )
}

fn check(name: &str, scenario: &Scenario, tolerance: f64) {
    let (portable, fast) = both(scenario);
    let mut any_differs = false;
    for (part, a, b) in [
        ("x_p", &portable.trace.x_p, &fast.trace.x_p),
        (
            "theta_hat",
            &portable.trace.theta_hat,
            &fast.trace.theta_hat,
        ),
        ("u", &portable.trace.u, &fast.trace.u),
        ("alpha", &portable.trace.alpha, &fast.trace.alpha),
        ("k", &portable.trace.k, &fast.trace.k),
    ] {
        if a.is_empty() {
            continue;
        }
        let (gap, differs) = relative_gap(a, b);
        assert!(
            gap <= tolerance,
            "{name}: {part} differs by {gap:e} (relative)"
        );
        any_differs |= differs;
    }
    if fused_available(isa()) {
        assert!(
            any_differs,
            "{name}: fast gave the portable bits on a CPU with FMA"
        );
    } else {
        assert!(
            !any_differs,
            "{name}: without FMA fast must compute portably"
        );
    }
}

#[test]
fn example1_fast_agrees_with_portable_to_rounding() {
    for adaptive in [false, true] {
        let scenario = example1(example1_second_level(adaptive), 30.0, 50);
        check(&format!("Example 1, adaptive {adaptive}"), &scenario, 1e-9);
    }
    let first_level = Controller::Indirect {
        theta0: vec![0.0, 0.0],
        gamma: 1.0,
        adaptive_law: Default::default(),
    };
    check("first level", &example1(first_level, 30.0, 50), 1e-9);
}

#[test]
fn a_long_time_varying_run_fast_agrees_with_portable_to_rounding() {
    let mut scenario = example1(example1_second_level(true), 200.0, 200);
    scenario.plant.theta = vec![
        Signal::constant(5.0).plus(Signal::sine(1.0, 0.1, 0.0)),
        Signal::constant(3.0).plus(Signal::sine(0.5, 0.05, 0.0)),
    ];
    check("time-varying plant, 200 s", &scenario, 1e-7);
}
