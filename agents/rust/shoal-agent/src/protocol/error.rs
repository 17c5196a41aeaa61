//! The one error type of the protocol layer: a reason that starts with the offending field's
//! path (`act.thrust[1]: expected a finite number, got nan`), as protocol/SPEC.md §6 asks.

use std::fmt;

/// A message that does not follow protocol/SPEC.md; the text names the field and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProtocolError(pub String);

impl ProtocolError {
    pub fn new(reason: impl Into<String>) -> Self {
        ProtocolError(reason.into())
    }

    pub fn reason(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for ProtocolError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ProtocolError {}

pub type Result<T> = std::result::Result<T, ProtocolError>;
