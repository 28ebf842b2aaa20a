//! One line for an error and its causes, each said once.
//!
//! Many of our error types put their cause in their own message ("cannot read X:
//! No such file") and also expose it as `source()`, so anyhow's `{:#}` would print the
//! cause twice. [`error_text`] joins the chain with ": " but skips a cause whose text
//! the line already holds. The binaries (`sim`, `learner`, `actor`) print errors with it.

/// `error`'s message followed by each cause not already part of the text.
pub fn error_text(error: &anyhow::Error) -> String {
    let mut text = error.to_string();
    for cause in error.chain().skip(1) {
        let cause = cause.to_string();
        if !text.contains(&cause) {
            text.push_str(": ");
            text.push_str(&cause);
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot read {path}: {source}")]
    struct ReadError {
        path: String,
        source: std::io::Error,
    }

    #[test]
    fn a_cause_already_in_the_message_is_said_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let error = anyhow::Error::new(ReadError {
            path: "x.json".into(),
            source: io,
        });
        assert_eq!(error_text(&error), "cannot read x.json: no such file");
        // A context line and a cause it does not mention are both kept.
        let error = error.context("loading the scenes");
        assert_eq!(
            error_text(&error),
            "loading the scenes: cannot read x.json: no such file"
        );
        let plain = anyhow::anyhow!("inner").context("outer");
        assert_eq!(error_text(&plain), "outer: inner");
    }
}
