//! JUnit XML for CI dashboards: one test suite per run, one test case per scenario ×
//! criterion plus a `run` case per scenario (the trials themselves: ERROR and FAIL of the
//! system land there). Failures carry the actual and expected values; an optional criterion
//! that fails is reported as skipped with its message, so it is visible but not red.

use super::judge::Verdict;
use super::run::ScenarioResult;
use crate::error::{HarnessError, Result};
use quick_junit::{NonSuccessKind, Report, TestCase, TestCaseStatus, TestSuite};
use std::path::Path;
use std::time::Duration;

fn status(verdict: Verdict, optional: bool, message: &str) -> TestCaseStatus {
    let mut status = match verdict {
        Verdict::Pass | Verdict::Acceptable => TestCaseStatus::success(),
        Verdict::Fail if optional => TestCaseStatus::skipped(),
        Verdict::Fail => TestCaseStatus::non_success(NonSuccessKind::Failure),
        Verdict::Error => TestCaseStatus::non_success(NonSuccessKind::Error),
    };
    if verdict != Verdict::Pass {
        status.set_message(message.to_owned());
    }
    status
}

/// The JUnit document of a run.
pub fn report(results: &[ScenarioResult]) -> Report {
    let mut report = Report::new("isotherm");
    let mut suite = TestSuite::new("isotherm run");
    for r in results {
        let run_verdict = match &r.reason {
            Some(_) if r.verdict == Verdict::Error => Verdict::Error,
            Some(_) if r.trials.iter().any(|t| matches!(t.outcome, super::trial::TrialOutcome::Failed(_))) => Verdict::Fail,
            _ => Verdict::Pass,
        };
        let wall: f64 = r.trials.iter().map(|t| t.system_wall_s).sum();
        let mut case = TestCase::new("run", status(run_verdict, false, r.reason.as_deref().unwrap_or("")));
        case.set_classname(r.name.clone());
        case.set_time(Duration::from_secs_f64(wall));
        suite.add_test_case(case);
        for c in &r.criteria {
            let mut case = TestCase::new(c.criterion.key.clone(), status(c.verdict, c.criterion.optional, &c.message));
            case.set_classname(r.name.clone());
            suite.add_test_case(case);
        }
    }
    report.add_test_suite(suite);
    report
}

/// Writes the JUnit file atomically.
pub fn write(path: &Path, results: &[ScenarioResult]) -> Result<()> {
    let text = report(results).to_string().map_err(|e| HarnessError::Other(format!("{}: {e}", path.display())))?;
    isotherm_sequence::atomic::write_file(path, text.as_bytes())?;
    Ok(())
}
