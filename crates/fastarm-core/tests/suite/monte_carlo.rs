//! The five-bar Monte Carlo: bit-for-bit the same on 1 and 2 threads and however the runs are
//! chunked; run `i` is seed `base_seed + i`; the statistics have the documented shape.

use fastarm_core::estimate::EstimationModel;
use fastarm_core::estimate::FilterKind;
use fastarm_core::models::fivebar::FiveBar;
use fastarm_core::sim::monte_carlo::{MonteCarloConfig, MonteCarloSummary, run, run_one, run_range, summarise};
use rayon::ThreadPoolBuilder;

const RUNS: usize = 12;

/// Both five-bar formulations.
const FORMULATIONS: [&str; 2] = ["paper", "consistent"];

fn config(filters: &[FilterKind]) -> MonteCarloConfig {
    MonteCarloConfig::paper_scenario(filters, &FORMULATIONS, 7, FiveBar::default()).unwrap()
}

fn on_threads(threads: usize, config: &MonteCarloConfig) -> MonteCarloSummary {
    let pool = ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| run(config, RUNS)).unwrap()
}

/// `PartialEq` of f64 is `==`; compare the bits so that even a NaN would have to match.
fn bits(summary: &MonteCarloSummary) -> Vec<u64> {
    summary
        .cases
        .iter()
        .flat_map(|c| {
            let rmse = c.rmse.iter().flat_map(|s| [s.mean, s.p05, s.p50, s.p95]);
            rmse.chain([c.nees.mean, c.nees.p05, c.nees.p50, c.nees.p95, c.nees_inside])
                .map(f64::to_bits)
                .collect::<Vec<_>>()
        })
        .collect()
}

#[test]
fn result_does_not_depend_on_the_thread_count() {
    let config = config(&[FilterKind::ExtendedKalman, FilterKind::Unscented]);
    let one = on_threads(1, &config);
    let two = on_threads(2, &config);
    assert_eq!(bits(&one), bits(&two));
    assert_eq!(one, two);
    // And not on the chunking: three uneven chunks, reduced together.
    let pool = ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let mut chunks = Vec::new();
    for range in [0..1, 1..8, 8..RUNS] {
        chunks.extend(pool.install(|| run_range(&config, range)).unwrap());
    }
    assert_eq!(bits(&summarise(&config, &chunks).unwrap()), bits(&one));
}

#[test]
fn runs_are_seeded_by_index_and_reproducible() {
    let config = config(&[FilterKind::ExtendedKalman]);
    let third = run_one(&config, 3).unwrap();
    assert_eq!((third.run, third.seed), (3, 10));
    assert_eq!(run_one(&config, 3).unwrap(), third);
    assert_ne!(run_one(&config, 4).unwrap().cases, third.cases);
    assert_eq!(run_range(&config, 2..5).unwrap()[1], third);
}

#[test]
fn summary_has_one_entry_per_case_with_finite_statistics() {
    let config = config(&FilterKind::ALL);
    let summary = run(&config, 4).unwrap();
    assert_eq!((summary.runs, summary.rows, summary.evaluated_rows), (4, 715, 643));
    assert_eq!(summary.cases.len(), 2 * FilterKind::ALL.len());
    for case in &summary.cases {
        let name = format!("{} {}", case.case.filter.name(), case.case.formulation.name);
        assert_eq!(case.states, case.case.formulation.states);
        for s in &case.rmse {
            assert!(s.mean.is_finite() && s.mean > 0.0, "{name}: {s:?}");
            assert!(s.p05 <= s.p50 && s.p50 <= s.p95, "{name}: {s:?}");
        }
        assert!(case.nees.mean.is_finite() && case.nees.mean > 0.0, "{name}");
        assert!((0.0..=1.0).contains(&case.nees_inside), "{name}");
        println!(
            "{name}: mean NEES {:.3} ({} states), {:.1} % inside {:?}, ddq_l1 RMSE {:.2}",
            case.nees.mean,
            case.states,
            100.0 * case.nees_inside,
            case.nees_interval,
            case.rmse[8].mean
        );
    }
}

#[test]
fn bad_studies_are_errors() {
    let robot = FiveBar::default();
    assert!(MonteCarloConfig::paper_scenario(&[], &FORMULATIONS, 1, robot).is_err());
    assert!(MonteCarloConfig::paper_scenario(&[FilterKind::ExtendedKalman], &[], 1, robot).is_err());
    assert!(
        MonteCarloConfig::paper_scenario(
            &[FilterKind::ExtendedKalman, FilterKind::ExtendedKalman],
            &FORMULATIONS,
            1,
            robot
        )
        .is_err()
    );
    assert!(FilterKind::by_name("kf").is_err());
    assert!(EstimationModel::fivebar("both", robot).is_err());
    assert!(MonteCarloConfig::paper_scenario(&[FilterKind::ExtendedKalman], &["both"], 1, robot).is_err());
    let config = config(&[FilterKind::ExtendedKalman]);
    assert!(run(&config, 0).is_err());
    // Chunks out of order are refused, not silently reduced.
    let chunk = run_range(&config, 1..3).unwrap();
    assert!(summarise(&config, &chunk).is_err());
    let overflowing =
        MonteCarloConfig::paper_scenario(&[FilterKind::ExtendedKalman], &FORMULATIONS, u64::MAX, robot).unwrap();
    assert!(run_one(&overflowing, 1).is_err());
}
