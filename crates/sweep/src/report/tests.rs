//! Unit tests of the ETA model and the cost scaling.

use super::*;

fn row(name: &str, state: State, n: usize, step: u64, total: u64, sps: f64) -> Row {
    Row {
        name: name.into(),
        id: "0".repeat(12),
        state,
        stale: false,
        strain: 0.0,
        target_strain: 1.0,
        fraction: step as f64 / total as f64,
        step,
        total_steps: total,
        steps_per_second: sps,
        error: None,
        host: None,
        n,
        wall_seconds: 0.0,
        eta_seconds: None,
        eta_measured: false,
        adaptive: false,
        weight: relative_cost(n, false, false),
    }
}

#[test]
fn unmeasured_jobs_scale_with_their_size_and_model() {
    // One full-Durian job of N = 1000 measured at 100 steps/s; pending jobs of 1000 steps:
    // the same N, 8× the bubbles, and mean field at the same N.
    let mut rows = vec![
        row("measured", State::Partial, 1000, 10, 1000, 100.0),
        row("same", State::Pending, 1000, 0, 1000, 0.0),
        row("big", State::Pending, 8000, 0, 1000, 0.0),
        row("mean_field", State::Pending, 1000, 0, 1000, 0.0),
    ];
    rows[3].weight = relative_cost(1000, true, false);
    totals(&mut rows, 1);
    let eta = |i: usize| rows[i].eta_seconds.unwrap();
    assert!((eta(1) - 10.0).abs() < 1e-9, "same: {}", eta(1));
    // 8× the bubbles at 8^0.4 ≈ 2.30× the cost per bubble-step.
    let big = 8.0 * 8f64.powf(SIZE_EXPONENT) * 10.0;
    assert!((eta(2) - big).abs() < 1e-6, "big: {} vs {big}", eta(2));
    assert!(
        (eta(3) - 10.0 * MEAN_FIELD_COST).abs() < 1e-9,
        "mf: {}",
        eta(3)
    );
    // Measured the other way round: a mean-field job predicts a full one 1/0.4× as long.
    let mut rows = vec![
        row("mf", State::Partial, 1000, 10, 1000, 100.0),
        row("full", State::Pending, 1000, 0, 1000, 0.0),
    ];
    rows[0].weight = relative_cost(1000, true, false);
    totals(&mut rows, 1);
    let full = rows[1].eta_seconds.unwrap();
    assert!((full - 10.0 / MEAN_FIELD_COST).abs() < 1e-9, "full: {full}");
}

#[test]
fn an_unmeasured_adaptive_job_is_estimated_from_the_adaptive_jobs_that_ran() {
    // A fixed-step job at 100 planned steps/s and an adaptive one at 400, both measured;
    // two pending jobs of 1000 planned steps, one of each kind.
    let mut rows = vec![
        row("fixed", State::Partial, 100, 10, 1000, 100.0),
        row("adaptive", State::Partial, 100, 10, 1000, 400.0),
        row("fixed_pending", State::Pending, 100, 0, 1000, 0.0),
        row("adaptive_pending", State::Pending, 100, 0, 1000, 0.0),
    ];
    rows[1].adaptive = true;
    rows[3].adaptive = true;
    totals(&mut rows, 1);
    let (f, a) = (rows[2].eta_seconds.unwrap(), rows[3].eta_seconds.unwrap());
    assert!((a - 1000.0 / 400.0).abs() < 1e-9, "adaptive: {a}");
    assert!((f - 1000.0 / 100.0).abs() < 1e-9, "fixed: {f}");
}

#[test]
fn eta_is_the_longest_first_schedule_not_steps_over_cores() {
    // One long job running at 100 steps/s with 10 000 steps left, and ten short pending
    // jobs of the same N, 100 steps each: at 2 workers the long job is the critical path
    // (100 s), whatever the number of workers.
    let mut rows = vec![row("long", State::Running, 100, 0, 10_000, 0.0)];
    rows[0].step = 1;
    rows[0].steps_per_second = 100.0;
    for i in 0..10 {
        rows.push(row(&format!("short{i}"), State::Pending, 100, 0, 100, 0.0));
    }
    for workers in [1, 2, 64] {
        let t = totals(&mut rows, workers);
        let eta = t.eta_seconds.unwrap();
        assert!(eta >= 99.9, "never shorter than the longest job: {eta}");
        if workers > 1 {
            assert!((eta - 99.99).abs() < 0.1, "{workers} workers: {eta}");
        } else {
            assert!((eta - 109.99).abs() < 0.1, "one worker does all: {eta}");
        }
        assert_eq!(t.longest.as_ref().unwrap().0, "long");
    }
    // Estimated jobs scale with N: a pending job with 4× the bubbles takes 4× as long per
    // step, times the growth of the cost per bubble-step.
    rows.push(row("big", State::Pending, 400, 0, 100, 0.0));
    totals(&mut rows, 2);
    let small = rows[1].eta_seconds.unwrap();
    let big = rows.last().unwrap().eta_seconds.unwrap();
    let expect = 4.0 * 4f64.powf(SIZE_EXPONENT);
    assert!((big / small - expect).abs() < 1e-9, "{big} vs {small}");
    assert!(!rows.last().unwrap().eta_measured && rows[0].eta_measured);
}

#[test]
fn eta_spread_comes_from_the_measured_costs() {
    let mut rows: Vec<Row> = [90.0, 100.0, 110.0]
        .iter()
        .enumerate()
        .map(|(i, &sps)| row(&format!("j{i}"), State::Partial, 100, 10, 1000, sps))
        .collect();
    let t = totals(&mut rows, 1);
    assert_eq!(t.measured_jobs, 3);
    assert!(
        t.eta_spread > 0.05 && t.eta_spread < 0.2,
        "{}",
        t.eta_spread
    );
    let mut none = vec![row("p", State::Pending, 100, 0, 1000, 0.0)];
    let t = totals(&mut none, 2);
    assert!(t.eta_seconds.is_none());
}

#[test]
fn durations_read_well() {
    assert_eq!(human_duration(45.2), "45 s");
    assert_eq!(human_duration(750.0), "12 min 30 s");
    assert_eq!(human_duration(3.0 * 3600.0 + 300.0), "3 h 05 min");
}
