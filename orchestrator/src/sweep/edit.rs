//! A run's scenario: the base scenario's TOML with the run's values written into it, or a
//! generated swarm with the run's generator parameters.

use super::axis::Scalar;
use super::SweepError;
use crate::generate::SwarmSpec;
use swarm_model::Dimension;

/// The fields that set the generator rather than the scenario: `generate.<name>`, and `seed`
/// for `generate.seed`.
pub fn generator_parameter(field: &str) -> Option<&str> {
    if field == "seed" {
        return Some("seed");
    }
    field.strip_prefix("generate.")
}

/// The generator's parameters a sweep starts from: a small planar swarm for 20 s.
pub fn default_swarm() -> SwarmSpec {
    SwarmSpec {
        agents: 16,
        leaders: 2,
        seed: 1,
        duration: 20.0,
        solver: "projection".into(),
        dimension: Dimension::Plane,
        safety: false,
        obstacles: 0,
    }
}

/// `spec` with the generator parameter `name` set to `value`.
pub fn set_generator(spec: &mut SwarmSpec, name: &str, value: &Scalar) -> Result<(), String> {
    let count = |what: &str| match value {
        Scalar::Integer(i) if *i >= 0 => Ok(*i as u64),
        _ => Err(format!(
            "generate.{what} is {value}: it must be a whole number, 0 or more"
        )),
    };
    match name {
        "agents" => spec.agents = count("agents")? as usize,
        "leaders" => spec.leaders = count("leaders")? as usize,
        "seed" => spec.seed = count("seed")?,
        "obstacles" => spec.obstacles = count("obstacles")? as usize,
        "duration_s" => match value.number() {
            Some(d) if d > 0.0 && d.is_finite() => spec.duration = d,
            _ => {
                return Err(format!(
                    "generate.duration_s is {value}: it must be a positive number of seconds"
                ))
            }
        },
        "solver" => match value {
            Scalar::Text(t) if t == "projection" || t == "clarabel" => spec.solver = t.clone(),
            _ => {
                return Err(format!(
                    "generate.solver is {value}: it must be projection or clarabel"
                ))
            }
        },
        "dimension" => match value {
            Scalar::Integer(2) => spec.dimension = Dimension::Plane,
            Scalar::Integer(3) => spec.dimension = Dimension::Space,
            _ => return Err(format!("generate.dimension is {value}: it must be 2 or 3")),
        },
        "safety" => match value {
            Scalar::Bool(b) => spec.safety = *b,
            _ => {
                return Err(format!(
                    "generate.safety is {value}: it must be true or false"
                ))
            }
        },
        other => {
            return Err(format!(
                "generate.{other} is not a generator parameter (agents, leaders, seed, duration_s, \
                 solver, dimension, safety, obstacles)"
            ))
        }
    }
    Ok(())
}

/// `table` with `value` at the dotted `field`: table keys, and array positions from 0
/// (`agents.3.dynamics`). A missing key is added (the scenario's own rules then judge it); a
/// float field keeps its type when given a whole number.
pub fn set_field(
    table: &mut toml::Table,
    field: &str,
    value: &toml::Value,
) -> Result<(), SweepError> {
    let parts: Vec<&str> = field.split('.').collect();
    let mut root = toml::Value::Table(std::mem::take(table));
    let result = set_in(&mut root, &parts, 0, value, field);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    result
}

fn set_in(
    node: &mut toml::Value,
    parts: &[&str],
    depth: usize,
    value: &toml::Value,
    field: &str,
) -> Result<(), SweepError> {
    let refuse = |rule: String| SweepError::Field {
        field: field.to_string(),
        rule,
    };
    let walked = parts[..depth].join(".");
    let (part, last) = (parts[depth], depth + 1 == parts.len());
    let child = match node {
        toml::Value::Table(t) if last => {
            let typed = typed_like(t.get(part), value);
            t.insert(part.to_string(), typed);
            return Ok(());
        }
        toml::Value::Table(t) => t
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default())),
        toml::Value::Array(a) => {
            let len = a.len();
            let entry = part
                .parse::<usize>()
                .ok()
                .and_then(|index| a.get_mut(index))
                .ok_or_else(|| {
                    refuse(format!(
                        "{walked} is a list of {len}: index it by a number from 0 to {}",
                        len.saturating_sub(1)
                    ))
                })?;
            if last {
                *entry = typed_like(Some(&*entry), value);
                return Ok(());
            }
            entry
        }
        _ => {
            return Err(refuse(format!(
                "{walked} is a value, not a table or a list"
            )))
        }
    };
    set_in(child, parts, depth + 1, value, field)
}

/// `value` in the type of what it replaces: a whole number written into a float stays a float.
fn typed_like(old: Option<&toml::Value>, value: &toml::Value) -> toml::Value {
    match (old, value) {
        (Some(toml::Value::Float(_)), toml::Value::Integer(i)) => toml::Value::Float(*i as f64),
        _ => value.clone(),
    }
}
