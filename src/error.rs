//! Errors that reach the user and their exit codes (docs/exit-codes.md): 1 a
//! failed accuracy gate, 2 bad input, 3 a simulation that blew up, 4 an
//! output that could not be written, 5 any other failure, 141 a closed stdout.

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

/// How much of a message or field name an error shows: a 1 MB bad value is
/// not echoed whole.
const MAX_MESSAGE_CHARS: usize = 300;
const MAX_FIELD_CHARS: usize = 80;

/// `s` cut to at most `max` characters, saying how much was cut.
fn cut(mut s: String, max: usize) -> String {
    if let Some((at, _)) = s.char_indices().nth(max) {
        let rest = s.len() - at;
        s.truncate(at);
        s.push_str(&format!("… ({rest} more bytes)"));
    }
    s
}

impl InputError {
    pub fn new(file: impl AsRef<Path>, message: impl Into<String>) -> Self {
        let message = cut(message.into(), MAX_MESSAGE_CHARS);
        Self { file: file.as_ref().to_path_buf(), line: None, field: None, message }
    }
    pub fn at_line(mut self, line: usize) -> Self {
        self.line = Some(line);
        self
    }
    pub fn field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(cut(field.into(), MAX_FIELD_CHARS));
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
    /// An output could not be written (a full disk, a failed standard output).
    /// A model evaluated outside a run (`itire tire`) gave a non-finite
    /// output: the same class as a simulation blow-up (exit code 3).
    #[error("{0}")]
    NonFinite(String),
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// An output file could not be written: names the file.
    #[error("{}: cannot write: {source}", .path.display())]
    Write { path: PathBuf, source: std::io::Error },
    /// An accuracy gate failed (exit code 1).
    #[error("gate failed: {0}")]
    Gate(String),
    #[error("{0}")]
    Other(String),
}

/// Writes `bytes` to standard output: a failure (a full disk, a closed pipe)
/// is an error naming it, not the panic of `println!`.
pub fn write_stdout(bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(bytes)
        .and_then(|()| out.flush())
        .map_err(|source| Error::Write { path: PathBuf::from("<standard output>"), source })
}

/// `println!` that returns a failed standard output as an [`Error`].
#[macro_export]
macro_rules! outln {
    () => { $crate::error::write_stdout(b"\n") };
    ($($arg:tt)*) => { $crate::error::write_stdout(format!("{}\n", format_args!($($arg)*)).as_bytes()) };
}

/// `print!` that returns a failed standard output as an [`Error`].
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => { $crate::error::write_stdout(format!($($arg)*).as_bytes()) };
}

/// The exit code of a write to a closed pipe (what a shell reports for a
/// writer killed by SIGPIPE); itire exits with it quietly.
pub const EXIT_CLOSED_PIPE: i32 = 141;

impl Error {
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Gate(_) => 1,
            Error::Input(_) => 2,
            Error::Simulation { .. } | Error::NonFinite(_) => 3,
            _ if self.is_closed_pipe() => EXIT_CLOSED_PIPE,
            Error::Io(_) | Error::Write { .. } => 4,
            Error::Other(_) => 5,
        }
    }
    /// Standard output's reader went away (`itire run lc --json | head -1`):
    /// not worth a message, as with other Unix tools.
    pub fn is_closed_pipe(&self) -> bool {
        matches!(self, Error::Io(e) | Error::Write { source: e, .. } if e.kind() == std::io::ErrorKind::BrokenPipe)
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
    let text = read_input(path)?;
    toml::from_str(&text).map_err(|e| InputError::from_toml(path, &text, &e))
}

/// The lines of `text`, each ended by `\n`, `\r\n` or a lone `\r` (old Mac
/// editors), as [`str::lines`] does for the first two.
pub fn text_lines(text: &str) -> impl Iterator<Item = &str> {
    let mut rest = text;
    std::iter::from_fn(move || {
        if rest.is_empty() {
            return None;
        }
        // By bytes (both ends are ASCII): a char pattern decodes every character.
        let (line, next) = match rest.bytes().position(|b| b == b'\n' || b == b'\r') {
            None => (rest, ""),
            Some(i) => (&rest[..i], &rest[i + if rest[i..].starts_with("\r\n") { 2 } else { 1 }..]),
        };
        rest = next;
        Some(line)
    })
}

/// The largest input file itire reads (a learned `.fis` block is ~3 MB): a
/// device such as /dev/zero or a huge file is refused, not read into memory.
pub const MAX_INPUT_BYTES: u64 = 64 << 20;

/// Reads a text input file: at most [`MAX_INPUT_BYTES`], UTF-8 (see
/// [`input_text`]). Every reader of a user's file goes through it.
pub fn read_input(path: &Path) -> Result<String, InputError> {
    read_input_capped(path, MAX_INPUT_BYTES)
}

/// [`read_input`] with another cap (tests).
pub fn read_input_capped(path: &Path, cap: u64) -> Result<String, InputError> {
    use std::io::Read;
    let cannot = |e: std::io::Error| InputError::new(path, format!("cannot read: {e}"));
    let file = std::fs::File::open(path).map_err(cannot)?;
    if file.metadata().is_ok_and(|m| m.is_dir()) {
        return Err(InputError::new(path, "is a folder: expected a file"));
    }
    // Sized once from the file's length (read_to_end through `take` would
    // grow and copy it in steps), still bounded by the cap.
    let len = file.metadata().map_or(0, |m| m.len());
    let mut bytes = Vec::with_capacity(len.min(cap + 1) as usize + 1);
    file.take(cap + 1).read_to_end(&mut bytes).map_err(cannot)?;
    if bytes.len() as u64 > cap {
        return Err(InputError::new(
            path,
            format!("larger than {} MiB, the most an input file may hold", cap >> 20),
        ));
    }
    input_text(path, bytes)
}

/// The text of an input file's bytes: UTF-8 (else an error naming the line
/// and byte offset of the first bad byte), without a leading byte-order mark
/// (spreadsheets and Windows editors write one; no reader treats it as data).
pub fn input_text(path: &Path, bytes: Vec<u8>) -> Result<String, InputError> {
    match String::from_utf8(bytes) {
        Ok(mut text) => {
            if text.starts_with('\u{feff}') {
                text.drain(..'\u{feff}'.len_utf8());
            }
            Ok(text)
        }
        Err(e) => {
            let bytes = e.as_bytes();
            let at = e.utf8_error().valid_up_to();
            let line = bytes[..at].iter().filter(|&&b| b == b'\n').count() + 1;
            Err(InputError::new(
                path,
                format!(
                    "not UTF-8 text: byte 0x{:02x} at byte offset {at} (save the file as UTF-8)",
                    bytes[at]
                ),
            )
            .at_line(line))
        }
    }
}

/// The 1-based line of a field given by its dotted path as the checks name it
/// (`sensor.layout.gauges[1].angle_deg`): tables, arrays of tables and dotted
/// keys are followed; when the field itself is not written (a default), the
/// line of the nearest enclosing table or key that is.
pub fn line_of_field(text: &str, path: &str) -> Option<usize> {
    let mut target = path;
    loop {
        let mut table = String::new();
        let mut seen: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
        for (i, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            let dotted =
                |k: &str| k.split('.').map(|p| p.trim().trim_matches('"')).collect::<Vec<_>>().join(".");
            if let Some(name) = line.strip_prefix("[[").and_then(|l| l.strip_suffix("]]")) {
                let name = dotted(name);
                let n = seen.entry(name.clone()).or_insert(0);
                table = format!("{name}[{n}]");
                *n += 1;
            } else if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
                table = dotted(name);
            } else if let Some((key, _)) = line.split_once('=') {
                let key = dotted(key);
                if table.is_empty() && key == target || format!("{table}.{key}") == target {
                    return Some(i + 1);
                }
                continue;
            } else {
                continue;
            }
            if table == target {
                return Some(i + 1);
            }
        }
        // Not written: the enclosing table or key.
        let cut = target.rfind(['.', '['])?;
        target = &target[..cut];
    }
}

/// The 1-based line where `key = ...` first appears.
pub fn line_of_key(text: &str, key: &str) -> Option<usize> {
    text.lines().position(|l| l.split_once('=').is_some_and(|(k, _)| k.trim() == key)).map(|i| i + 1)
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
    fn lines_end_at_any_line_ending() {
        for text in ["a\nb\n", "a\r\nb\r\n", "a\rb\r", "a\nb", "a\rb"] {
            assert_eq!(text_lines(text).collect::<Vec<_>>(), ["a", "b"], "{text:?}");
        }
        assert_eq!(text_lines("a\n\nb").collect::<Vec<_>>(), ["a", "", "b"]);
        assert_eq!(text_lines("").count(), 0);
    }

    #[test]
    fn long_messages_are_cut() {
        let e = InputError::new("f", "x".repeat(1_000_000)).field("y".repeat(1000));
        assert!(e.to_string().len() < 600, "{}", e.to_string().len());
        assert!(e.message.contains("more bytes"), "{}", e.message);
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
