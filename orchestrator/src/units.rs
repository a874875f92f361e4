//! The units the command line takes: durations with a unit, seconds, and their bounds.

use std::fmt;
use std::time::Duration;

/// A value a duration flag cannot take, naming the flag.
#[derive(Clone, Debug, PartialEq)]
pub enum UnitError {
    /// Not seconds nor a duration with units.
    NotADuration { flag: String, text: String },
    /// Not positive, not finite or longer than [`MAX_DURATION_S`]; `text` as written, when
    /// the value was written with units.
    OutOfRange {
        flag: String,
        value: f64,
        text: Option<String>,
    },
}

impl fmt::Display for UnitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UnitError::NotADuration { flag, text } => write!(
                f,
                "{flag} {text:?}: expected seconds or a duration like 200ms, 90s, 10m, 1h, 1h30m"
            ),
            UnitError::OutOfRange { flag, value, text } => {
                if let Some(text) = text {
                    write!(f, "{flag} {text:?}: ")?;
                }
                write!(
                    f,
                    "{flag} must be a positive number of seconds of at most {MAX_DURATION_S} (a year), not {value:?}"
                )
            }
        }
    }
}

impl std::error::Error for UnitError {}

/// The longest duration any flag takes (a year): beyond, a number is a typo, not a plan.
pub const MAX_DURATION_S: f64 = 365.0 * 24.0 * 3600.0;

/// Parses `90`, `90s`, `10m`, `1h`, `1h30m` given to `--duration`.
pub fn parse_duration(text: &str) -> Result<Duration, UnitError> {
    parse_duration_flag("--duration", text)
}

/// Parses a positive duration given to `flag` as seconds or `90s`, `10m`, `1h`, `1h30m`, at most
/// [`MAX_DURATION_S`].
pub fn parse_duration_flag(flag: &str, text: &str) -> Result<Duration, UnitError> {
    let bad = || UnitError::NotADuration {
        flag: flag.to_string(),
        text: text.to_string(),
    };
    let millis = text.strip_suffix("ms").map(str::parse::<f64>);
    let total = match (millis, text.parse::<f64>()) {
        (Some(Ok(ms)), _) => ms / 1000.0,
        (Some(Err(_)), _) => return Err(bad()),
        (None, Ok(s)) => s,
        (None, Err(_)) => {
            let mut total = 0.0;
            let mut number = String::new();
            for c in text.chars() {
                if c.is_ascii_digit() || c == '.' {
                    number.push(c);
                    continue;
                }
                let unit = match c {
                    'h' => 3600.0,
                    'm' => 60.0,
                    's' => 1.0,
                    _ => return Err(bad()),
                };
                total += number.parse::<f64>().map_err(|_| bad())? * unit;
                number.clear();
            }
            if !number.is_empty() {
                return Err(bad());
            }
            total
        }
    };
    seconds(flag, total).map_err(|e| match e {
        UnitError::OutOfRange { flag, value, .. } => UnitError::OutOfRange {
            flag,
            value,
            text: Some(text.to_string()),
        },
        other => other,
    })
}

/// `value` seconds as a duration, if it is positive, finite and at most [`MAX_DURATION_S`];
/// otherwise the rule it breaks.
pub fn seconds(flag: &str, value: f64) -> Result<Duration, UnitError> {
    if !(value.is_finite() && value > 0.0 && value <= MAX_DURATION_S) {
        return Err(UnitError::OutOfRange {
            flag: flag.to_string(),
            value,
            text: None,
        });
    }
    Ok(Duration::from_secs_f64(value))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_as_people_write_them() {
        assert_eq!(parse_duration("90").unwrap(), Duration::from_secs(90));
        assert_eq!(parse_duration("1h30m").unwrap(), Duration::from_secs(5400));
        assert_eq!(parse_duration("10m").unwrap(), Duration::from_secs(600));
        assert_eq!(parse_duration("2.5s").unwrap(), Duration::from_millis(2500));
        for bad in ["", "0", "-5", "1x", "1h5", "h"] {
            let e = parse_duration(bad).unwrap_err().to_string();
            assert!(e.contains("--duration"), "{bad}: {e}");
        }
    }
}
