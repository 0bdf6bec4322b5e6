//! One line for an error and its causes, each said once.
//!
//! Many errors here and in the crates below put their cause in their own
//! message *and* expose it as `source()` (an `io::Error` inside "cannot read
//! FILE: ..." is the common case), so printing the chain the usual way,
//! `{:#}`, says the cause twice. This walks the chain and appends a cause
//! only when the text so far does not already contain it.

use std::error::Error;

/// `error: cause: cause ...`, skipping a cause already in the text.
pub fn describe(error: &(dyn Error + 'static)) -> String {
    let mut text = error.to_string();
    let mut cause = error.source();
    while let Some(c) = cause {
        let said = c.to_string();
        if !text.contains(&said) {
            text.push_str(": ");
            text.push_str(&said);
        }
        cause = c.source();
    }
    text
}

#[cfg(test)]
mod tests {
    use super::describe;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot read bundle.json: {source}")]
    struct Repeats {
        source: std::io::Error,
    }

    #[derive(Debug, thiserror::Error)]
    #[error("starting the gateway")]
    struct Context {
        #[source]
        source: Repeats,
    }

    #[test]
    fn a_cause_already_in_the_message_is_said_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = Context {
            source: Repeats { source: io },
        };
        assert_eq!(
            describe(&e),
            "starting the gateway: cannot read bundle.json: no such file"
        );
    }
}
