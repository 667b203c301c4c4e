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

impl InputError {
    /// Turns a `toml` deserialization error into an error naming the line and
    /// the field (the last key of the path toml reports, when it gives one).
    pub fn from_toml(file: impl AsRef<Path>, text: &str, err: &toml::de::Error) -> Self {
        let mut e = InputError::new(file, err.message().to_string());
        if let Some(span) = err.span() {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            e = e.at_line(line);
            // The key the span points at, when it is `key = value`.
            let line_text = text.lines().nth(line - 1).unwrap_or("");
            if let Some((key, _)) = line_text.split_once('=') {
                let key = key.trim();
                if !key.is_empty() && !key.starts_with('[') {
                    e = e.field(key);
                }
            }
        }
        e
    }
}

/// Reads a TOML file into `T`, with errors naming file, line and field.
pub fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, InputError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| InputError::new(path, format!("cannot read: {e}")))?;
    toml::from_str(&text).map_err(|e| InputError::from_toml(path, &text, &e))
}
