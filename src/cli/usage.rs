//! Usage errors: a command line that cannot be carried out as given.
//!
//! `main` exits with status 2 for these, as for the parser's own errors (an unknown flag, a
//! value out of its range), and with 1 when a file or path is the problem (an input
//! missing or malformed, an output that cannot be written where or as named). A flag value
//! that only the command can check — a radius that is not positive, flags that contradict
//! each other, a frame range or camera the scene does not have — is a usage error too.

use std::fmt;

/// A command line that cannot be carried out as given (see the module docs).
#[derive(Debug)]
pub struct UsageError(pub String);

impl fmt::Display for UsageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// A [`UsageError`] with `message`, as an `anyhow` error.
pub fn usage_error(message: String) -> anyhow::Error {
    anyhow::Error::new(UsageError(message))
}

/// Returns early with a [`UsageError`] whose message is formatted like `format!`.
macro_rules! usage_bail {
    ($($arg:tt)*) => {
        return Err($crate::cli::usage::usage_error(format!($($arg)*)))
    };
}
pub(crate) use usage_bail;

/// True when `e` is a usage error: a [`UsageError`], or a setting the library refused.
#[must_use]
pub fn is_usage_error(e: &anyhow::Error) -> bool {
    e.downcast_ref::<UsageError>().is_some()
        || matches!(
            e.downcast_ref::<raymap::Error>(),
            Some(raymap::Error::InvalidSetting(_))
        )
}
