//! Every shipped scenario loads, and every point of every shipped sweep is a valid scenario.

use isotherm::harness::scenario::HarnessScenario;
use isotherm::harness::{run, sweep};
use std::path::PathBuf;

#[test]
fn shipped_scenarios_and_sweep_points_are_valid() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let files = run::collect(&[root]).unwrap();
    assert!(files.len() >= 15, "expected the quickstart, self-test and stress scenarios, found {files:?}");
    let mut points = 0;
    for file in &files {
        let scenario = HarnessScenario::load(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        if !scenario.sweep.is_empty() {
            let jobs = sweep::jobs(&scenario, &scenario.sweep).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            let expected: usize = scenario.sweep.iter().map(|(_, v)| v.len()).product();
            assert_eq!(jobs.len(), expected);
            points += jobs.len();
        }
    }
    assert!(points >= 4 * 4, "the stress sweeps should have several points each ({points})");
}
