//! How an error is told: its message and each cause after it, as `outer: inner: innermost`.

use std::error::Error;

/// The whole chain of `error` on one line.
pub fn chain(error: &dyn Error) -> String {
    let mut text = error.to_string();
    let mut cause = error.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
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
        assert_eq!(chain(&e), "cannot write report.json: disk full");
    }
}
