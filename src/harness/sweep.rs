//! `isotherm sweep`: a grid over scenario keys (`--set key=v1,v2` or a `[sweep]` table), K
//! seeds per point, one trial each — the "breaking point" curve of a system under synthetic
//! degradation. Writes `sweep.csv` (one row per grid point and seed), `sweep.json`,
//! `sweep.html` (each metric against the first parameter: mean ± std over seeds, failed and
//! errored trials marked with red crosses) and the usual `summary.json` / `report.html`.

use super::plots;
use super::run::{self, Job, RunOptions, ScenarioResult};
use super::scenario::HarnessScenario;
use crate::error::{HarnessError, Result};
use crate::evaluation::METRICS;
use std::fmt::Write as _;

/// Parses `key=v1,v2,...`; each value is read as TOML (numbers, booleans, quoted strings) or else as a bare string.
pub fn parse_set(text: &str) -> Result<(String, Vec<toml::Value>)> {
    let (key, values) = text.split_once('=').ok_or_else(|| HarnessError::Other(format!("--set {text:?}: expected key=v1,v2,...")))?;
    let key = key.trim();
    if key.is_empty() || values.trim().is_empty() {
        return Err(HarnessError::Other(format!("--set {text:?}: expected key=v1,v2,...")));
    }
    let parsed = values
        .split(',')
        .map(|v| {
            let v = v.trim();
            toml::from_str::<toml::Table>(&format!("v = {v}"))
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(v.to_owned()))
        })
        .collect();
    Ok((key.to_owned(), parsed))
}

/// Sets `a.b.c = value` in a TOML table, creating the intermediate tables.
pub fn set_dotted(table: &mut toml::Table, key: &str, value: toml::Value) -> std::result::Result<(), String> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().filter(|l| !l.is_empty()).ok_or("empty key")?;
    let mut current = table;
    for part in parts {
        let entry = current.entry(part.to_owned()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        current = entry.as_table_mut().ok_or_else(|| format!("{part} is not a table"))?;
    }
    current.insert(last.to_owned(), value);
    Ok(())
}

fn value_label(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The scenario with `overrides` applied (and its `[sweep]` table removed).
pub fn variant(base: &HarnessScenario, overrides: &[(String, toml::Value)]) -> Result<HarnessScenario> {
    let path = &base.loaded.path;
    let mut table: toml::Table = toml::from_str(&base.loaded.text).map_err(|e| HarnessError::Other(format!("{}: {e}", path.display())))?;
    table.remove("sweep");
    for (key, value) in overrides {
        set_dotted(&mut table, key, value.clone()).map_err(|m| HarnessError::Other(format!("sweep key {key}: {m}")))?;
    }
    let text = toml::to_string(&table).map_err(|e| HarnessError::Other(e.to_string()))?;
    let describe = || overrides.iter().map(|(k, v)| format!("{k} = {}", value_label(v))).collect::<Vec<_>>().join(", ");
    HarnessScenario::from_text(path, text).map_err(|e| HarnessError::Other(format!("sweep point {}: {e}", describe())))
}

/// The grid of jobs: the cartesian product of the axes (first axis varies slowest).
pub fn jobs(base: &HarnessScenario, axes: &[(String, Vec<toml::Value>)]) -> Result<Vec<Job>> {
    if axes.is_empty() {
        return Err(HarnessError::config(&base.loaded.path, None, "sweep", "nothing to sweep: give --set key=v1,v2 or a [sweep] table"));
    }
    let mut points: Vec<Vec<(String, toml::Value)>> = vec![Vec::new()];
    for (key, values) in axes {
        points =
            points.into_iter().flat_map(|p| values.iter().map(move |v| [p.clone(), vec![(key.clone(), v.clone())]].concat())).collect();
    }
    points
        .into_iter()
        .map(|overrides| {
            let label = overrides.iter().map(|(k, v)| format!("{}={}", k, value_label(v))).collect::<Vec<_>>().join(",");
            Ok(Job { name: format!("{}[{label}]", base.name()), scenario: variant(base, &overrides)?, parameters: overrides })
        })
        .collect()
}

/// Runs a sweep and writes its outputs; returns the results.
pub fn sweep(base: &HarnessScenario, axes: &[(String, Vec<toml::Value>)], options: &RunOptions) -> Result<Vec<ScenarioResult>> {
    let jobs = jobs(base, axes)?;
    let results = run::execute(&jobs, options)?;
    if options.shard.is_some() {
        return Ok(results);
    }
    let out = &options.out;
    isotherm_sequence::atomic::write_file(&out.join("sweep.csv"), csv(axes, &results).as_bytes())?;
    let doc = serde_json::json!({
        "axes": axes.iter().map(|(k, v)| serde_json::json!({"key": k, "values": v})).collect::<Vec<_>>(),
        "summary": run::summary_json(&results, options.seeds),
    });
    run::write_json(&out.join("sweep.json"), &doc)?;
    run::write_json(&out.join("summary.json"), &run::summary_json(&results, options.seeds))?;
    isotherm_sequence::atomic::write_file(&out.join("sweep.html"), html(base.name(), axes, &results).as_bytes())?;
    super::report::write(out, &format!("isotherm sweep: {}", base.name()), &results)?;
    Ok(results)
}

/// One row per grid point and seed.
pub fn csv(axes: &[(String, Vec<toml::Value>)], results: &[ScenarioResult]) -> String {
    let mut out = String::new();
    let header: Vec<String> = axes
        .iter()
        .map(|(k, _)| k.clone())
        .chain(["seed".into(), "status".into()])
        .chain(METRICS.iter().map(|m| (*m).to_owned()))
        .collect();
    let _ = writeln!(out, "{}", header.join(","));
    for r in results {
        for t in &r.trials {
            let mut row: Vec<String> = axes.iter().map(|(k, _)| r.parameters.get(k).map(value_label).unwrap_or_default()).collect();
            row.push(t.seed.to_string());
            row.push(t.outcome.status().into());
            row.extend(METRICS.iter().map(|m| t.score.as_ref().and_then(|s| s.metric(m)).map(|v| format!("{v:.9}")).unwrap_or_default()));
            let _ = writeln!(out, "{}", row.join(","));
        }
    }
    out
}

fn numeric(v: &toml::Value, index: usize) -> f64 {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64)).unwrap_or(index as f64)
}

/// The sweep page: a table and a plot per metric against the first axis.
pub fn html(name: &str, axes: &[(String, Vec<toml::Value>)], results: &[ScenarioResult]) -> String {
    let (x_key, x_values) = &axes[0];
    let mut body = format!("<!DOCTYPE html><html><head><meta charset='utf-8'><title>sweep {0}</title></head><body style='font-family:sans-serif'><h1>sweep: {0}</h1>", super::report::escape(name));
    body.push_str("<table border='1' cellpadding='4' style='border-collapse:collapse'><tr><th>point</th><th>verdict</th><th>trials</th><th>ATE RMSE mean ± std [m]</th></tr>");
    for r in results {
        let ate = r.metrics.get("ate_rmse_m").map_or("—".into(), |s| format!("{:.5} ± {:.5}", s.mean, s.std));
        let _ = write!(
            body,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{ate}</td></tr>",
            super::report::escape(&r.name),
            r.verdict.as_str(),
            r.trials.len()
        );
    }
    body.push_str("</table><div>");
    // Group the other axes' combinations into separate curves (one plot each).
    let mut groups: Vec<(String, Vec<&ScenarioResult>)> = Vec::new();
    for r in results {
        let rest: Vec<String> = r.parameters.iter().filter(|(k, _)| *k != x_key).map(|(k, v)| format!("{k}={}", value_label(v))).collect();
        let label = rest.join(", ");
        match groups.iter_mut().find(|(l, _)| *l == label) {
            Some((_, members)) => members.push(r),
            None => groups.push((label, vec![r])),
        }
    }
    for metric in ["ate_rmse_m", "rpe_trans_pct", "ate_rot_rmse_deg", "coverage"] {
        for (label, members) in &groups {
            let x_of = |r: &ScenarioResult| {
                let v = r.parameters.get(x_key);
                let index = v.and_then(|v| x_values.iter().position(|x| x == v)).unwrap_or(0);
                v.map_or(0.0, |v| numeric(v, index))
            };
            let points: Vec<(f64, f64, f64)> =
                members.iter().filter_map(|r| r.metrics.get(metric).map(|s| (x_of(r), s.mean, s.std))).collect();
            let failures: Vec<f64> = members
                .iter()
                .flat_map(|r| r.trials.iter().filter(|t| !matches!(t.outcome, super::trial::TrialOutcome::Scored)).map(|_| x_of(r)))
                .collect();
            if points.is_empty() && failures.is_empty() {
                continue;
            }
            let title = if label.is_empty() { metric.to_owned() } else { format!("{metric} ({label})") };
            body.push_str(&plots::sweep(&title, x_key, metric, &points, &failures));
        }
    }
    body.push_str("</div><p>Crosses: failed or errored trials. Error bars: ± one standard deviation over seeds.</p></body></html>\n");
    body
}

/// Axes from `--set` flags, else from the scenario's `[sweep]` table.
pub fn axes(base: &HarnessScenario, sets: &[String]) -> Result<Vec<(String, Vec<toml::Value>)>> {
    if sets.is_empty() {
        return Ok(base.sweep.clone());
    }
    sets.iter().map(|s| parse_set(s)).collect()
}
