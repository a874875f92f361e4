//! A run's figures from its report, and `sweep.csv`: one row per run, the swept values, how
//! the run ended, and the figures.

use super::{RunRow, Sweep};
use serde_json::Value;
use std::io::Write;

/// Report fields that describe the scenario or name agents, not how the run went.
const NOT_FIGURES: [&str; 4] = ["agents", "references", "levels", "safety.min_distance_pair"];

/// Every figure of `report` (report.json as a value), by dotted name: numbers, booleans (0/1) and
/// words as they are; a list by its length (`.count`), the time rigidity was lost in all
/// (`rigidity_lost_s`); maps by agent id summed over the agents (`followers.qp.solves`), so a
/// swarm of any size has the same columns.
pub fn figures(report: &Value) -> Vec<(String, Value)> {
    let mut out: Vec<(String, Value)> = Vec::new();
    walk(report, String::new(), false, &mut out);
    if let Some(intervals) = report["rigidity_lost_intervals"].as_array() {
        let lost: f64 = intervals
            .iter()
            .filter_map(|i| Some(i.get(1)?.as_f64()? - i.get(0)?.as_f64()?))
            .fold(0.0, |total, d| total + d);
        out.push(("rigidity_lost_s".into(), Value::from(lost)));
    }
    out
}

fn walk(v: &Value, path: String, per_agent: bool, out: &mut Vec<(String, Value)>) {
    if NOT_FIGURES.contains(&path.as_str()) {
        return;
    }
    let leaf = |out: &mut Vec<(String, Value)>, value: Value| {
        if !per_agent {
            out.push((path.clone(), value));
            return;
        }
        // A per-agent figure: summed into the one column.
        let sum = value.as_f64().unwrap_or(0.0);
        match out.iter_mut().find(|(name, _)| *name == path) {
            Some((_, total)) => *total = Value::from(total.as_f64().unwrap_or(0.0) + sum),
            None => out.push((path.clone(), Value::from(sum))),
        }
    };
    match v {
        Value::Object(map) => {
            let by_agent = !map.is_empty() && map.keys().all(|k| k.parse::<u32>().is_ok());
            for (key, child) in map {
                let child_path = if by_agent {
                    path.clone()
                } else if path.is_empty() {
                    key.clone()
                } else {
                    format!("{path}.{key}")
                };
                walk(child, child_path, per_agent || by_agent, out);
            }
        }
        Value::Array(items) if !per_agent => {
            out.push((format!("{path}.count"), Value::from(items.len())));
        }
        Value::Array(_) => {}
        Value::Bool(b) => leaf(out, Value::from(u8::from(*b))),
        Value::Number(_) => leaf(out, v.clone()),
        // Words describe the scenario, but for how the run ended.
        Value::String(_) if !per_agent && path.starts_with("completion.") => {
            out.push((path, v.clone()))
        }
        Value::String(_) => {}
        Value::Null if !per_agent => out.push((path, Value::Null)),
        Value::Null => {}
    }
}

/// The figures a study looks at first, in this order; the rest follow by name.
const LEADING: [&str; 14] = [
    "completion.ended",
    "final.formation_error_mean",
    "final.bearing_error_mean",
    "max_formation_error",
    "min_log10_det_bff",
    "min_lambda_min_bff",
    "rigidity_lost_intervals.count",
    "rigidity_lost_s",
    "reference_link_breaks.count",
    "mode_switches",
    "safety.min_distance",
    "safety.violation_ticks",
    "safety.obstacle_violation_ticks",
    "wall_time_s",
];

/// The columns of the figures over all rows: [`LEADING`] first, then by name.
pub fn figure_columns(rows: &[RunRow]) -> Vec<String> {
    let mut columns: Vec<String> = Vec::new();
    for row in rows {
        if let Ok(figures) = &row.outcome {
            for (name, _) in figures {
                if !columns.contains(name) {
                    columns.push(name.clone());
                }
            }
        }
    }
    let rank = |c: &String| LEADING.iter().position(|l| l == c).unwrap_or(LEADING.len());
    columns.sort_by(|a, b| rank(a).cmp(&rank(b)).then_with(|| a.cmp(b)));
    columns
}

/// `sweep.csv`: `run`, the swept fields, `status` (`ok`, `failed`, or `not run` when the sweep
/// was stopped first), `error`, the figures.
pub fn write_csv(out: &mut impl Write, sweep: &Sweep, rows: &[RunRow]) -> std::io::Result<()> {
    let columns = figure_columns(rows);
    let mut header = vec!["run".to_string()];
    header.extend(sweep.axes.iter().map(|a| a.field.clone()));
    header.extend(["status".to_string(), "error".to_string()]);
    header.extend(columns.iter().cloned());
    writeln!(
        out,
        "{}",
        header
            .iter()
            .map(|h| quoted(h))
            .collect::<Vec<_>>()
            .join(",")
    )?;
    for row in rows {
        let mut cells = vec![row.index.to_string()];
        cells.extend(row.values.iter().map(|v| quoted(&v.to_string())));
        match &row.outcome {
            Ok(figures) => {
                cells.extend(["ok".to_string(), String::new()]);
                for c in &columns {
                    let cell = figures.iter().find(|(n, _)| n == c).map(|(_, v)| v);
                    cells.push(match cell {
                        Some(Value::String(s)) => quoted(s),
                        Some(Value::Null) | None => String::new(),
                        Some(v) => v.to_string(),
                    });
                }
            }
            Err(e) => {
                let status = if row.ran { "failed" } else { "not run" };
                cells.extend([status.to_string(), quoted(e)]);
                cells.extend(columns.iter().map(|_| String::new()));
            }
        }
        writeln!(out, "{}", cells.join(","))?;
    }
    Ok(())
}

/// A CSV cell: quoted when it holds a comma, a quote or a line break.
fn quoted(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_flatten_sum_per_agent_maps_and_count_lists() {
        let report = serde_json::json!({
            "scenario": "s",
            "completion": {"complete": true, "ended": "completed"},
            "final": {"formation_error_mean": 0.5},
            "agents": [1, 2, 3],
            "rigidity_lost_intervals": [[1.0, 1.5], [2.0, 4.0]],
            "mode_switches": {"3": 2, "4": 5},
            "followers": {"3": {"qp": {"solves": 10}}, "4": {"qp": {"solves": 7}}},
            "safety": {"min_obstacle_distance": null, "brakes": 0},
        });
        let f = figures(&report);
        let get = |name: &str| f.iter().find(|(n, _)| n == name).map(|(_, v)| v.clone());
        assert_eq!(get("final.formation_error_mean"), Some(Value::from(0.5)));
        assert_eq!(get("mode_switches"), Some(Value::from(7.0)));
        assert_eq!(get("followers.qp.solves"), Some(Value::from(17.0)));
        assert_eq!(get("rigidity_lost_intervals.count"), Some(Value::from(2)));
        assert_eq!(get("rigidity_lost_s"), Some(Value::from(2.5)));
        assert_eq!(get("completion.complete"), Some(Value::from(1)));
        assert_eq!(get("safety.min_obstacle_distance"), Some(Value::Null));
        assert_eq!(get("agents.count"), None);
        assert_eq!(get("scenario"), None);
        assert_eq!(get("completion.ended"), Some(Value::from("completed")));
    }

    #[test]
    fn cells_with_commas_or_quotes_are_quoted() {
        assert_eq!(quoted("a,b"), "\"a,b\"");
        assert_eq!(quoted("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(quoted("plain"), "plain");
    }
}
