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
    /// The simulation produced a non-finite state or left its valid envelope;
    /// `run` names the scenario (maneuver, speed, seed) once it is known.
    #[error("{}simulation stopped at t = {t:.4} s: {what}", .run.as_deref().map(|r| format!("{r}: ")).unwrap_or_default())]
    Simulation { t: f64, what: String, run: Option<String> },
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
    pub fn simulation(t: f64, what: impl Into<String>) -> Self {
        Error::Simulation { t, what: what.into(), run: None }
    }
    /// Names the run a simulation error happened in (other errors pass).
    pub fn in_run(self, name: impl FnOnce() -> String) -> Self {
        match self {
            Error::Simulation { t, what, run: None } => Error::Simulation { t, what, run: Some(name()) },
            e => e,
        }
    }
    pub fn usage(message: impl Into<String>) -> Self {
        Error::Input(InputError::new("<command line>", message))
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Writes `contents` to `path` atomically: a temp file in the same folder, then
/// a rename, so a failed run never leaves a partial output file. A path that
/// exists and is not a regular file (a folder, a device) is refused; through a
/// symbolic link, the file it points to is replaced. Errors name the path.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), InputError> {
    check_output_file(path)?;
    let target = if path.is_file() {
        std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
    } else {
        path.to_path_buf()
    };
    let dir = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let written = std::fs::write(&tmp, contents).and_then(|()| std::fs::rename(&tmp, &target));
    written.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        InputError::new(path, format!("cannot write: {e}"))
    })
}

/// Checks, before the work that produces it, that an output file can go to
/// `path`: not a folder or a device, and its folder exists or can be made.
pub fn check_output_file(path: &Path) -> Result<(), InputError> {
    if std::fs::metadata(path).is_ok_and(|m| !m.is_file()) {
        return Err(InputError::new(path, "exists and is not a regular file: give a file name"));
    }
    match path.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(dir) => create_dir_all(dir),
        None => Ok(()),
    }
}

/// A number as an error message shows it: in scientific notation when very
/// large or small (Rust's `{}` writes 1e300 with all its 301 digits).
pub fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e7).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `std::fs::create_dir_all`, with an error that names the folder.
pub fn create_dir_all(dir: &Path) -> Result<(), InputError> {
    std::fs::create_dir_all(dir).map_err(|e| InputError::new(dir, format!("cannot create this folder: {e}")))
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

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("itire-atomic-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn numbers_in_messages_stay_short() {
        assert_eq!(num(1e300), "1e300");
        assert_eq!(num(-2.5e-9), "-2.5e-9");
        assert_eq!(num(565.0), "565");
        assert_eq!(num(-5.0), "-5");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(f64::NAN), "NaN");
    }

    #[test]
    fn write_atomic_refuses_a_folder_and_leaves_nothing_behind() {
        let dir = scratch("folder");
        let target = dir.join("out.json");
        std::fs::create_dir(&target).unwrap();
        let e = write_atomic(&target, b"{}").unwrap_err();
        assert!(e.to_string().contains("out.json") && e.to_string().contains("not a regular file"), "{e}");
        assert!(target.is_dir(), "the folder was replaced");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "a temp file was left");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn write_atomic_through_a_link_replaces_the_file_it_points_to() {
        let dir = scratch("link");
        let real = dir.join("real.txt");
        let link = dir.join("link.txt");
        std::fs::write(&real, b"old").unwrap();
        std::os::unix::fs::symlink(&real, &link).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink(), "the link was replaced");
        assert_eq!(std::fs::read(&real).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 2, "a temp file was left");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
