//! What a sweep varies: `--set FIELD=VALUES`, each field's values for the grid, or the range a
//! random draw is taken from.

use super::SweepError;
use crate::generate::SplitMix;

/// One value of a swept field, typed as TOML types it.
#[derive(Clone, Debug, PartialEq)]
pub enum Scalar {
    Integer(i64),
    Float(f64),
    Bool(bool),
    Text(String),
}

impl Scalar {
    /// `"3"` an integer, `"1.5"` or `"1e-3"` a float, `"true"` a boolean, anything else text.
    fn parse(text: &str) -> Scalar {
        let text = text.trim();
        if let Ok(i) = text.parse::<i64>() {
            Scalar::Integer(i)
        } else if let Ok(x) = text.parse::<f64>() {
            Scalar::Float(x)
        } else if let Ok(b) = text.parse::<bool>() {
            Scalar::Bool(b)
        } else {
            Scalar::Text(text.to_string())
        }
    }

    /// As a number, where it is one (booleans as 0 and 1).
    pub fn number(&self) -> Option<f64> {
        match self {
            Scalar::Integer(i) => Some(*i as f64),
            Scalar::Float(x) => Some(*x),
            Scalar::Bool(b) => Some(f64::from(u8::from(*b))),
            Scalar::Text(_) => None,
        }
    }

    pub fn to_toml(&self) -> toml::Value {
        match self {
            Scalar::Integer(i) => toml::Value::Integer(*i),
            Scalar::Float(x) => toml::Value::Float(*x),
            Scalar::Bool(b) => toml::Value::Boolean(*b),
            Scalar::Text(t) => toml::Value::String(t.clone()),
        }
    }
}

impl std::fmt::Display for Scalar {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Scalar::Integer(i) => write!(f, "{i}"),
            Scalar::Float(x) => write!(f, "{x}"),
            Scalar::Bool(b) => write!(f, "{b}"),
            Scalar::Text(t) => write!(f, "{t}"),
        }
    }
}

/// The values of one field.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    /// `a,b,c`: these (a random draw picks one).
    List(Vec<Scalar>),
    /// `from:to:points`: evenly spaced, both ends included (a draw is uniform in between).
    Linear { from: f64, to: f64, points: usize },
    /// `from..to`: every integer, both ends included (a draw is one of them).
    Integers { from: i64, to: i64 },
}

/// `--set FIELD=VALUES`.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// A dotted path into the scenario (`sensing.eta`, `agents.3.dynamics`), or a generator
    /// parameter (`generate.agents`, `seed`).
    pub field: String,
    pub values: Values,
}

/// Grids larger than this are refused (a typo in a point count, not a study).
pub const MAX_RUNS: usize = 1_000_000;

impl Axis {
    pub fn parse(argument: &str) -> Result<Axis, SweepError> {
        let bad = |rule: &str| SweepError::Set {
            argument: argument.to_string(),
            rule: rule.to_string(),
        };
        let (field, spec) = argument
            .split_once('=')
            .ok_or_else(|| bad("it must read FIELD=VALUES"))?;
        let field = field.trim();
        if field.is_empty() || field.split('.').any(str::is_empty) {
            return Err(bad("the field must be a dotted path such as sensing.eta"));
        }
        let spec = spec.trim();
        let values = if let Some((from, to)) = spec.split_once("..") {
            let (from, to) = (from.trim().parse::<i64>(), to.trim().parse::<i64>());
            match (from, to) {
                (Ok(from), Ok(to)) if from <= to => Values::Integers { from, to },
                (Ok(_), Ok(_)) => return Err(bad("in from..to, from must not exceed to")),
                _ => return Err(bad("from..to takes two integers")),
            }
        } else if spec.matches(':').count() == 2 {
            let parts: Vec<&str> = spec.split(':').collect();
            let number = |k: usize| {
                parts[k]
                    .trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
            };
            let points = parts[2].trim().parse::<usize>().ok().filter(|&p| p >= 1);
            match (number(0), number(1), points) {
                (Some(from), Some(to), Some(points)) => Values::Linear { from, to, points },
                _ => {
                    return Err(bad(
                        "from:to:points takes two numbers and a count of at least 1",
                    ))
                }
            }
        } else if spec.is_empty() {
            return Err(bad("no values after ="));
        } else {
            Values::List(spec.split(',').map(Scalar::parse).collect())
        };
        Ok(Axis {
            field: field.to_string(),
            values,
        })
    }

    /// The field's values on the grid, in order.
    pub fn grid(&self) -> Vec<Scalar> {
        match &self.values {
            Values::List(v) => v.clone(),
            Values::Linear {
                from, points: 1, ..
            } => vec![Scalar::Float(*from)],
            Values::Linear { from, to, points } => (0..*points)
                .map(|k| Scalar::Float(from + (to - from) * k as f64 / (*points - 1) as f64))
                .collect(),
            Values::Integers { from, to } => (*from..=*to).map(Scalar::Integer).collect(),
        }
    }

    /// How many values the grid has.
    pub fn len(&self) -> usize {
        match &self.values {
            Values::List(v) => v.len(),
            Values::Linear { points, .. } => *points,
            Values::Integers { from, to } => (to - from) as usize + 1,
        }
    }

    /// Never true: every parsed axis has a value.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// One random draw.
    pub(super) fn draw(&self, rng: &mut SplitMix) -> Scalar {
        match &self.values {
            Values::List(v) => v[rng.below(v.len() as u64) as usize].clone(),
            Values::Linear { from, to, .. } => {
                let unit = (rng.next() >> 11) as f64 / (1u64 << 53) as f64;
                Scalar::Float(from + (to - from) * unit)
            }
            Values::Integers { from, to } => {
                let span = (to - from) as u64 + 1;
                Scalar::Integer(from + rng.below(span) as i64)
            }
        }
    }
}

/// Every combination of the axes' values, the last axis fastest.
pub fn grid(axes: &[Axis]) -> Result<Vec<Vec<Scalar>>, SweepError> {
    let runs = axes
        .iter()
        .try_fold(1usize, |n, a| n.checked_mul(a.len()))
        .filter(|&n| n <= MAX_RUNS)
        .ok_or(SweepError::TooManyRuns { limit: MAX_RUNS })?;
    let values: Vec<Vec<Scalar>> = axes.iter().map(Axis::grid).collect();
    let mut out = Vec::with_capacity(runs);
    for k in 0..runs {
        let mut rest = k;
        let mut row = vec![Scalar::Integer(0); axes.len()];
        for (a, v) in values.iter().enumerate().rev() {
            row[a] = v[rest % v.len()].clone();
            rest /= v.len();
        }
        out.push(row);
    }
    Ok(out)
}

/// `draws` random combinations, the same for the same `seed`.
pub fn random(axes: &[Axis], draws: usize, seed: u64) -> Result<Vec<Vec<Scalar>>, SweepError> {
    if draws > MAX_RUNS {
        return Err(SweepError::TooManyRuns { limit: MAX_RUNS });
    }
    let mut rng = SplitMix(seed);
    Ok((0..draws)
        .map(|_| axes.iter().map(|a| a.draw(&mut rng)).collect())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_form_of_values_parses_to_its_grid() {
        let a = Axis::parse("sensing.eta=1.2:1.6:5").unwrap();
        let got: Vec<f64> = a.grid().iter().filter_map(Scalar::number).collect();
        assert_eq!(got.len(), 5);
        assert!((got[0] - 1.2).abs() < 1e-15 && (got[4] - 1.6).abs() < 1e-15);
        assert!((got[2] - 1.4).abs() < 1e-12);
        let s = Axis::parse("seed=1..100").unwrap();
        assert_eq!(s.len(), 100);
        assert_eq!(s.grid()[99], Scalar::Integer(100));
        let l = Axis::parse("controller.qp_solver=projection,clarabel").unwrap();
        assert_eq!(l.grid()[1], Scalar::Text("clarabel".into()));
    }

    #[test]
    fn malformed_sets_name_the_argument_and_the_rule() {
        for bad in ["eta", "=1", "a..b=1", "x=3..1", "x=1:2:0", "x=1:b:3", "x="] {
            let e = Axis::parse(bad).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }

    #[test]
    fn the_grid_is_every_combination_last_axis_fastest() {
        let axes = [
            Axis::parse("a=1,2").unwrap(),
            Axis::parse("b=x,y,z").unwrap(),
        ];
        let g = grid(&axes).unwrap();
        assert_eq!(g.len(), 6);
        assert_eq!(g[1], vec![Scalar::Integer(1), Scalar::Text("y".into())]);
        assert_eq!(g[3], vec![Scalar::Integer(2), Scalar::Text("x".into())]);
        let huge = [
            Axis::parse("a=0..999999").unwrap(),
            Axis::parse("b=0..9").unwrap(),
        ];
        assert!(grid(&huge).is_err());
    }

    #[test]
    fn draws_stay_in_range_and_repeat_with_the_seed() {
        let axes = [
            Axis::parse("a=0.5:1.5:2").unwrap(),
            Axis::parse("b=3..5").unwrap(),
        ];
        let d = random(&axes, 200, 9).unwrap();
        assert_eq!(d, random(&axes, 200, 9).unwrap());
        for row in &d {
            let a = row[0].number().unwrap();
            let b = row[1].number().unwrap();
            assert!((0.5..=1.5).contains(&a) && (3.0..=5.0).contains(&b));
        }
        assert_ne!(d, random(&axes, 200, 10).unwrap());
    }
}
