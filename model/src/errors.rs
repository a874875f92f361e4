//! How an error is told: its message and each cause after it, as `outer: inner: innermost`.
//! Every binary and every report that carries an error's text tells it this way.

use std::error::Error;
use std::fmt;

/// Displays `error` with its whole chain of causes on one line.
pub struct DisplayChain<'a>(pub &'a dyn Error);

impl fmt::Display for DisplayChain<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)?;
        let mut source = self.0.source();
        while let Some(s) = source {
            write!(f, ": {s}")?;
            source = s.source();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot write report.json")]
    struct Outer(#[source] std::io::Error);

    #[test]
    fn every_cause_follows_its_effect() {
        let e = Outer(std::io::Error::other("disk full"));
        assert_eq!(
            DisplayChain(&e).to_string(),
            "cannot write report.json: disk full"
        );
    }
}
