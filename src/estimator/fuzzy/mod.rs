//! Mamdani and zero- and first-order Takagi–Sugeno fuzzy inference engine (seed §3.2:
//! triangular terms, centroid).
//!
//! * [`model`]: the plain-data engine description (`EngineDef`);
//! * [`engine`]: the compiled `Engine`, its `Scratch` and the inference loop
//!   (table-indexed rule activation, no allocation per inference);
//! * [`defuzz`]: exact analytic centroid, fuzzylite midpoint and MATLAB
//!   discrete sampling;
//! * [`sugeno`]: the Takagi–Sugeno system equal to a product/sum Mamdani one;
//! * [`fis`], [`fll`], [`fld`]: MATLAB `.fis`, fuzzylite `.fll` / `.fld` I/O.

pub mod defuzz;
pub mod engine;
pub mod fis;
pub mod fld;
pub mod fll;
pub mod model;
pub mod sugeno;
pub mod terms;

use std::path::Path;

pub use engine::{Engine, InvalidEngine, Scratch, bench_block, random_rows};
pub use model::{
    Connective, Defuzz, EngineDef, InputVariable, NoRule, OutputVariable, Proposition, Rule, SNorm, TNorm,
};
pub use terms::{LINEAR_MAX_INPUTS, LinearFn, Mf, Term, strong_partition, uniform_partition};

use crate::error::InputError;

/// Shortest representation that parses back to the same `f64` (always ≥ the
/// precision needed for lossless round trips); `nan`, `inf`, `-inf` as
/// fuzzylite writes them.
pub fn fmt_num(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        format!("{x:?}")
    }
}

/// The file kinds we read and write, by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Fis,
    Fll,
}

impl Format {
    pub fn of(path: &Path) -> Result<Format, InputError> {
        match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
            Some("fis") => Ok(Format::Fis),
            Some("fll") => Ok(Format::Fll),
            _ => Err(InputError::new(path, "unknown engine format (expected .fis or .fll)")),
        }
    }
}

/// Reads a `.fis` or `.fll` file into a definition, validated
/// ([`EngineDef::validate`]).
pub fn read_def(path: &Path) -> crate::Result<EngineDef> {
    match Format::of(path)? {
        Format::Fis => fis::read(path),
        Format::Fll => fll::read(path),
    }
}

/// Reads and compiles a `.fis` or `.fll` file.
pub fn load(path: &Path) -> crate::Result<Engine> {
    Ok(Engine::compile(read_def(path)?))
}

/// Writes `def` as `.fis` or `.fll` (by extension, atomically). `resolution`
/// is the `Centroid N` written to FLL for outputs whose defuzzifier FLL cannot
/// express (exact, discrete).
pub fn save(path: &Path, def: &EngineDef, resolution: usize) -> crate::Result<()> {
    let text = match Format::of(path)? {
        Format::Fis => fis::to_string(def),
        Format::Fll => fll::to_string(def, resolution),
    }
    .map_err(|m| InputError::new(path, m))?;
    crate::error::write_atomic(path, text.as_bytes())?;
    Ok(())
}
