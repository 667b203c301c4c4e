//! Errors that reach the user. Bad input exits with code 2, a simulation that
//! blows up with code 3, a failed accuracy gate with code 1.

use std::fmt;
use std::path::{Path, PathBuf};

/// A problem with an input file or a command-line value: names the file, the
/// line (1-based, when known), the field and what was expected.
#[derive(Debug, Clone, PartialEq)]
pub struct InputError {
    pub file: PathBuf,
    pub line: Option<usize>,
    pub field: Option<String>,
    pub message: String,
}

impl InputError {
    pub fn new(file: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Self { file: file.as_ref().to_path_buf(), line: None, field: None, message: message.into() }
    }
    pub fn at_line(mut self, line: usize) -> Self {
        self.line = Some(line);
        self
    }
    pub fn field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if let Some(field) = &self.field {
            write!(f, ": field `{field}`")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for InputError {}

/// Everything a command can fail with.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{0}")]
    Input(#[from] InputError),
    /// The simulation produced a non-finite state or left its valid envelope.
    #[error("simulation stopped at t = {t:.4} s: {what}")]
    Simulation { t: f64, what: String },
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// An accuracy gate failed (exit code 1).
    #[error("gate failed: {0}")]
    Gate(String),
    #[error("{0}")]
    Other(String),
}

impl Error {
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) => 2,
            Error::Simulation { .. } => 3,
            Error::Gate(_) => 1,
            Error::Io(_) | Error::Other(_) => 1,
        }
    }
    pub fn usage(message: impl Into<String>) -> Self {
        Error::Input(InputError::new("<command line>", message))
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Writes `contents` to `path` atomically: a temp file in the same folder, then
/// a rename, so a failed run never leaves a partial output file.
pub fn write_atomic(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    std::fs::write(&tmp, contents)?;
    std::fs::rename(&tmp, path)
}
