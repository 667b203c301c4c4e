//! MATLAB / Octave `.fis` (Version 2.0 text format) import and export.
//!
//! Supported: `Type='mamdani'`, `AndMethod` min|prod, `OrMethod` max|probor,
//! `ImpMethod` min|prod, `AggMethod` max|probor|sum, `DefuzzMethod='centroid'`,
//! MF types trimf / trapmf / gaussmf / gbellmf, and zero-order
//! `Type='sugeno'` (`DefuzzMethod='wtaver'`, output MFs `constant`, one
//! parameter), rules with don't-care (0),
//! `not` (negative index), weights and AND (1) / OR (2) connectives, and
//! fuzzylite's extension keys `LockRange`, `Default`, `LockPrevious`,
//! `Enabled`. Anything else is an error naming file, line and keyword.
//! We write the settings MATLAB lacks (input/output lock-range, default
//! value, hold-previous) as `%itire: Key=Value` comment lines, which MATLAB
//! and fuzzylite skip and our importer reads, so round trips are lossless.
//!
//! A `.fis` carries no centroid resolution, so the imported defuzzifier is our
//! `Exact` centroid when every output term is triangular/trapezoidal and
//! MATLAB's 101-point discrete centroid otherwise. No-rule: the `Default`
//! extension value, else NaN (fuzzylite's behaviour; MATLAB would use mid-range).

use std::path::Path;

use super::fll::parse_num;
use super::fmt_num;
use super::model::{
    Connective, Defuzz, EngineDef, InputVariable, NoRule, OutputVariable, Proposition, Rule, SNorm, TNorm,
    check_range,
};
use super::terms::{LINEAR_MAX_INPUTS, LinearFn, Mf, Term};
use crate::error::InputError;

/// Prefix of the comment lines carrying settings MATLAB's format lacks.
pub const ITIRE_DIRECTIVE: &str = "%itire:";

#[derive(Clone, Copy, PartialEq)]
enum Sec {
    None,
    System,
    Input(usize),
    Output(usize),
    Rules,
}

struct VarBuild {
    name: Option<String>,
    range: Option<(f64, f64)>,
    terms: Vec<(usize, Term)>,
    /// The highest MF number seen. A learned block has tens of thousands,
    /// written in order: each is then new if it is above the last.
    max_mf: usize,
    /// MF numbers seen, once one came out of order.
    seen: Option<std::collections::HashSet<usize>>,
    lock_range: bool,
    default: f64,
    hold: bool,
    line: usize,
    /// `NumMFs=` (count, line), checked against the MF lines found.
    num_mfs: Option<(usize, usize)>,
}

impl VarBuild {
    fn new(line: usize) -> Self {
        VarBuild {
            name: None,
            range: None,
            terms: Vec::new(),
            max_mf: 0,
            seen: None,
            lock_range: false,
            default: f64::NAN,
            hold: false,
            line,
            num_mfs: None,
        }
    }

    /// Records MF number `k`; false when it was seen before.
    fn first_sight(&mut self, k: usize) -> bool {
        if self.seen.is_none() && k > self.max_mf {
            self.max_mf = k;
            return true;
        }
        let terms = &self.terms;
        self.seen.get_or_insert_with(|| terms.iter().map(|(k, _)| *k).collect()).insert(k)
    }
}

/// Removes a `%` / `#` comment that is outside quotes.
fn strip_comment(line: &str) -> &str {
    if !line.bytes().any(|b| b == b'%' || b == b'#') {
        return line;
    }
    let mut quoted = false;
    for (i, c) in line.char_indices() {
        match c {
            '\'' => quoted = !quoted,
            '%' | '#' if !quoted => return &line[..i],
            _ => {}
        }
    }
    line
}

/// A `.fis` T-norm name (AndMethod, ImpMethod).
fn fis_tnorm(name: &str) -> std::result::Result<TNorm, String> {
    match name {
        "min" => Ok(TNorm::Min),
        "prod" => Ok(TNorm::Prod),
        m => Err(format!("`{m}` is not supported (min, prod)")),
    }
}

/// A `.fis` S-norm name (OrMethod; AggMethod also takes `sum`).
fn fis_snorm(name: &str, allow_sum: bool) -> std::result::Result<SNorm, String> {
    match name {
        "max" => Ok(SNorm::Max),
        "probor" => Ok(SNorm::Probor),
        "sum" if allow_sum => Ok(SNorm::Sum),
        m if allow_sum => Err(format!("`{m}` is not supported (max, probor, sum)")),
        m => Err(format!("`{m}` is not supported (max, probor)")),
    }
}

fn unquote(v: &str) -> String {
    unquoted(v).to_string()
}

/// `v` trimmed, without its leading and trailing quotes (`trim_matches('\'')`,
/// by bytes: a quote is ASCII, so the cuts fall on character boundaries).
fn unquoted(v: &str) -> &str {
    let v = v.trim();
    let b = v.as_bytes();
    let start = b.iter().position(|&c| c != b'\'').unwrap_or(b.len());
    let end = b.iter().rposition(|&c| c != b'\'').map_or(start, |i| i + 1);
    &v[start..end]
}

/// The most inputs (or outputs) a `.fis` may number: sections are held by
/// number, so `[Input99999999]` must not size a table.
const MAX_VARIABLES: usize = 1024;

/// Parses FIS text; `file` is only used in error messages.
pub fn parse(text: &str, file: &Path) -> Result<EngineDef, InputError> {
    parse_with(text, file, true)
}

/// [`parse`] with every rule line read by the general rule reader: the
/// reference the plain-line scanner is checked against (tests, fuzzing).
#[doc(hidden)]
pub fn parse_reference(text: &str, file: &Path) -> Result<EngineDef, InputError> {
    parse_with(text, file, false)
}

/// `fast`: plain rule lines go through [`parse_rule_plain`].
fn parse_with(text: &str, file: &Path, fast: bool) -> Result<EngineDef, InputError> {
    let err = |line: usize, key: &str, msg: String| InputError::new(file, msg).at_line(line).field(key);
    let mut sec = Sec::None;
    let mut name = String::new();
    let mut conj = TNorm::Min;
    let mut disj = SNorm::Max;
    let mut imp = TNorm::Min;
    let mut agg = SNorm::Max;
    let mut counts: [Option<(usize, usize)>; 3] = [None; 3]; // NumInputs, NumOutputs, NumRules (value, line)
    let mut have_type = false;
    let mut sugeno = false;
    // (value, line) of DefuzzMethod, checked against the type once both are read.
    let mut defuzz_method: Option<(String, usize)> = None;
    let mut type_line = 0;
    let mut inputs: Vec<Option<VarBuild>> = Vec::new();
    let mut outputs: Vec<Option<VarBuild>> = Vec::new();
    let mut rule_lines: Vec<(usize, &str)> = Vec::new();
    let mut params = Vec::new();
    for (idx, raw) in crate::error::text_lines(text).enumerate() {
        let ln = idx + 1;
        // Our extension directives hide in comments so MATLAB and fuzzylite
        // (which skip `%` lines) still read the file.
        let directive = raw.trim_start().strip_prefix(ITIRE_DIRECTIVE);
        let line = match directive {
            Some(d) => d.trim(),
            None => strip_comment(raw).trim(),
        };
        if line.is_empty() || line.starts_with("//") {
            continue;
        }
        if line.starts_with('[') {
            let Some(head) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) else {
                return Err(err(ln, line, format!("malformed section header `{line}`")));
            };
            let number = |prefix: &str| {
                head.strip_prefix(prefix).and_then(|n| n.parse::<usize>().ok()).filter(|&n| n >= 1)
            };
            if let Some(n) = number("Input").or_else(|| number("Output"))
                && n > MAX_VARIABLES
            {
                let m = format!("section [{head}]: at most {MAX_VARIABLES} variables of a kind");
                return Err(err(ln, head, m));
            }
            sec = if head == "System" {
                Sec::System
            } else if head == "Rules" {
                Sec::Rules
            } else if let Some(n) = number("Input") {
                if inputs.len() < n {
                    inputs.resize_with(n, || None);
                }
                if inputs[n - 1].is_some() {
                    return Err(err(ln, head, format!("section [{head}] appears twice")));
                }
                inputs[n - 1] = Some(VarBuild::new(ln));
                Sec::Input(n - 1)
            } else if let Some(n) = number("Output") {
                if outputs.len() < n {
                    outputs.resize_with(n, || None);
                }
                if outputs[n - 1].is_some() {
                    return Err(err(ln, head, format!("section [{head}] appears twice")));
                }
                outputs[n - 1] = Some(VarBuild::new(ln));
                Sec::Output(n - 1)
            } else {
                return Err(err(ln, head, format!("unknown section [{head}]")));
            };
            continue;
        }
        if sec == Sec::Rules {
            rule_lines.push((ln, line));
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            return Err(err(ln, line, format!("expected `Key=Value`, found `{line}`")));
        };
        let (key, value) = (key.trim(), value.trim());
        if directive.is_some() && !matches!(key, "LockRange" | "Default" | "LockPrevious") {
            return Err(err(ln, key, format!("unknown {ITIRE_DIRECTIVE} directive `{key}`")));
        }
        let int = |v: &str| v.parse::<usize>().map_err(|_| err(ln, key, format!("`{v}` is not a count")));
        match sec {
            Sec::None => return Err(err(ln, key, "key outside any section".into())),
            Sec::Rules => unreachable!(),
            Sec::System => match key {
                "Name" => name = unquote(value),
                "Type" => {
                    let t = unquote(value);
                    sugeno = t.eq_ignore_ascii_case("sugeno");
                    if !sugeno && !t.eq_ignore_ascii_case("mamdani") {
                        return Err(err(
                            ln,
                            key,
                            format!("FIS type `{t}` is not supported (mamdani or sugeno)"),
                        ));
                    }
                    have_type = true;
                    type_line = ln;
                }
                "Version" => {}
                "NumInputs" => counts[0] = Some((int(value)?, ln)),
                "NumOutputs" => counts[1] = Some((int(value)?, ln)),
                "NumRules" => counts[2] = Some((int(value)?, ln)),
                "AndMethod" => conj = fis_tnorm(&unquote(value)).map_err(|m| err(ln, key, m))?,
                "OrMethod" => disj = fis_snorm(&unquote(value), false).map_err(|m| err(ln, key, m))?,
                "ImpMethod" => imp = fis_tnorm(&unquote(value)).map_err(|m| err(ln, key, m))?,
                "AggMethod" => agg = fis_snorm(&unquote(value), true).map_err(|m| err(ln, key, m))?,
                "DefuzzMethod" => defuzz_method = Some((unquote(value), ln)),
                _ => return Err(err(ln, key, format!("unknown [System] key `{key}`"))),
            },
            Sec::Input(i) | Sec::Output(i) => {
                let is_out = matches!(sec, Sec::Output(_));
                let v = if is_out { outputs[i].as_mut() } else { inputs[i].as_mut() }.unwrap();
                let flag = |v: &str| match v {
                    "1" | "true" => Ok(true),
                    "0" | "false" => Ok(false),
                    _ => Err(err(ln, key, format!("expected 0 or 1, found `{v}`"))),
                };
                match key {
                    "Name" => v.name = Some(unquote(value)),
                    "Range" => v.range = Some(parse_range(value).map_err(|m| err(ln, key, m))?),
                    "NumMFs" => {
                        let n = int(value)?;
                        // A learned block's output has one term per rule: room
                        // for them at once, bounded by what the text can hold
                        // (an MF line is longer than 16 bytes).
                        v.terms.reserve(n.min(text.len() / 16).saturating_sub(v.terms.len()));
                        v.num_mfs = Some((n, ln));
                    }
                    "LockRange" => v.lock_range = flag(value)?,
                    "Enabled" => {
                        if !flag(value)? {
                            return Err(err(ln, key, "disabled variables are not supported".into()));
                        }
                    }
                    "Default" if is_out => v.default = parse_num(value).map_err(|m| err(ln, key, m))?,
                    "LockPrevious" | "LockValid" if is_out => v.hold = flag(value)?,
                    _ if key.starts_with("MF") => {
                        let k = key[2..]
                            .parse::<usize>()
                            .ok()
                            .filter(|&k| k >= 1)
                            .ok_or_else(|| err(ln, key, format!("bad MF key `{key}`")))?;
                        if !v.first_sight(k) {
                            return Err(err(ln, key, format!("{key} defined twice")));
                        }
                        v.terms.push((k, parse_mf(value, &mut params).map_err(|m| err(ln, key, m))?));
                    }
                    _ => return Err(err(ln, key, format!("unknown variable key `{key}`"))),
                }
            }
        }
    }
    if !have_type {
        return Err(InputError::new(file, "missing [System] Type").field("Type"));
    }
    if let Some((m, ln)) = &defuzz_method {
        let expected = if sugeno { "wtaver" } else { "centroid" };
        if m != "wtaver" && m != "centroid" {
            return Err(err(
                *ln,
                "DefuzzMethod",
                format!("DefuzzMethod `{m}` is not supported (centroid for mamdani, wtaver for sugeno)"),
            ));
        }
        if m != expected {
            let kind = if sugeno { "sugeno" } else { "mamdani" };
            return Err(err(
                type_line,
                "Type",
                format!("a {kind} FIS defuzzifies by {expected}, but line {ln} says DefuzzMethod='{m}'"),
            ));
        }
    }
    let finish = |list: Vec<Option<VarBuild>>,
                  what: &str,
                  count_line: Option<usize>|
     -> Result<Vec<VarBuild>, InputError> {
        let starts: Vec<Option<usize>> = list.iter().map(|v| v.as_ref().map(|v| v.line)).collect();
        let list_line = |i: usize| starts[i..].iter().flatten().next().copied().unwrap_or(1);
        list.into_iter()
            .enumerate()
            .map(|(i, v)| {
                let v = v.ok_or_else(|| {
                    // Where the count that asks for it is, else where a later one starts.
                    let line = count_line.unwrap_or_else(|| list_line(i));
                    err(line, &format!("{what}{}", i + 1), format!("section [{what}{}] is missing", i + 1))
                })?;
                if v.name.is_none() {
                    return Err(err(v.line, "Name", format!("[{what}{}] has no Name", i + 1)));
                }
                if v.range.is_none() {
                    return Err(err(v.line, "Range", format!("[{what}{}] has no Range", i + 1)));
                }
                Ok(v)
            })
            .collect()
    };
    let inputs = finish(inputs, "Input", counts[0].map(|c| c.1))?;
    let outputs = finish(outputs, "Output", counts[1].map(|c| c.1))?;
    // The terms of `v`, the variable of section [`section`], in MF order.
    let terms = |v: &mut VarBuild, section: &str| -> Result<Vec<Term>, InputError> {
        let mut t = std::mem::take(&mut v.terms);
        t.sort_by_key(|(k, _)| *k);
        for (j, (k, _)) in t.iter().enumerate() {
            if *k != j + 1 {
                return Err(err(v.line, &format!("MF{}", j + 1), format!("MF{} is missing", j + 1)));
            }
        }
        if let Some((n, ln)) = v.num_mfs
            && n != t.len()
        {
            let found = t.len();
            return Err(err(
                ln,
                "NumMFs",
                format!("[{section}] expects {n} MF lines (MF1..MF{n}), found {found}"),
            ));
        }
        Ok(t.into_iter().map(|(_, t)| t).collect())
    };
    let mut def = EngineDef {
        name,
        inputs: Vec::new(),
        outputs: Vec::new(),
        rules: Vec::new(),
        conjunction: conj,
        disjunction: disj,
        implication: imp,
    };
    for (i, mut v) in inputs.into_iter().enumerate() {
        let (min, max) = v.range.unwrap();
        let terms = terms(&mut v, &format!("Input{}", i + 1))?;
        def.inputs.push(InputVariable { name: v.name.unwrap(), min, max, lock_range: v.lock_range, terms });
    }
    for (o, mut v) in outputs.into_iter().enumerate() {
        let (min, max) = v.range.unwrap();
        let terms = terms(&mut v, &format!("Output{}", o + 1))?;
        if let Some(k) = terms.iter().position(|t| t.mf.is_sugeno() != sugeno) {
            let (kind, want) = if sugeno {
                ("sugeno", "constant or linear")
            } else {
                ("mamdani", "neither constant nor linear")
            };
            return Err(err(
                v.line,
                &format!("MF{}", k + 1),
                format!("[Output{}] MF{}: the output MFs of a {kind} FIS are {want}", o + 1, k + 1),
            ));
        }
        let defuzz = if sugeno {
            Defuzz::WeightedAverage
        } else if terms.iter().all(|t| t.mf.is_piecewise_linear()) {
            Defuzz::Exact
        } else {
            Defuzz::MATLAB
        };
        def.outputs.push(OutputVariable {
            name: v.name.unwrap(),
            min,
            max,
            lock_range: v.lock_range,
            terms,
            aggregation: agg,
            defuzz,
            no_rule: if v.hold { NoRule::HoldPrevious } else { NoRule::Default },
            default: v.default,
        });
    }
    let declared = [def.inputs.len(), def.outputs.len()];
    for (k, what) in ["NumInputs", "NumOutputs"].iter().enumerate() {
        if let Some((n, ln)) = counts[k]
            && n != declared[k]
        {
            return Err(err(ln, what, format!("{what}={n} but {} sections found", declared[k])));
        }
    }
    def.rules = parse_rules(&rule_lines, &def, fast).map_err(|(ln, kw, m)| err(ln, &kw, m))?;
    if let Some((n, ln)) = counts[2]
        && n != def.rules.len()
    {
        return Err(err(ln, "NumRules", format!("NumRules={n} but {} rules found", def.rules.len())));
    }
    def.validate().map_err(|m| InputError::new(file, m))?;
    Ok(def)
}

/// Reads and parses a `.fis` file.
pub fn read(path: &Path) -> crate::Result<EngineDef> {
    let text = crate::error::read_input(path)?;
    Ok(parse(&text, path)?)
}

fn parse_vector(v: &str) -> Result<Vec<f64>, String> {
    let mut out = Vec::new();
    parse_numbers_into(v, &mut out)?;
    Ok(out)
}

/// The numbers of `[a b c]` (spaces or commas) into `out`, cleared first.
fn parse_numbers_into(v: &str, out: &mut Vec<f64>) -> Result<(), String> {
    let inner = v
        .trim()
        .strip_prefix('[')
        .and_then(|s| s.strip_suffix(']'))
        .ok_or_else(|| format!("expected `[numbers]`, found `{v}`"))?;
    out.clear();
    if inner.is_ascii() {
        // By bytes: the separators `char::is_whitespace` and `,` of ASCII text.
        let separator = |b: &u8| matches!(b, b' ' | b'\t' | b'\n' | b'\x0b' | b'\x0c' | b'\r' | b',');
        for t in inner.as_bytes().split(separator).filter(|s| !s.is_empty()) {
            // ASCII, so a valid `str`.
            out.push(parse_num(std::str::from_utf8(t).map_err(|e| e.to_string())?)?);
        }
        return Ok(());
    }
    for t in inner.split(|c: char| c.is_whitespace() || c == ',').filter(|s| !s.is_empty()) {
        out.push(parse_num(t)?);
    }
    Ok(())
}

fn parse_range(v: &str) -> Result<(f64, f64), String> {
    match parse_vector(v)?.as_slice() {
        &[a, b] => check_range(a, b).map(|()| (a, b)),
        _ => Err(format!("expected `[min max]`, found `{v}`")),
    }
}

/// `'name':'type',[params]`; `params` is scratch space.
fn parse_mf(v: &str, params: &mut Vec<f64>) -> Result<Term, String> {
    let (name, rest) =
        v.split_once(':').ok_or_else(|| format!("expected `'name':'type',[params]`, found `{v}`"))?;
    let (kind, list) =
        rest.split_once(',').ok_or_else(|| format!("expected `'type',[params]`, found `{rest}`"))?;
    let (name, kind) = (unquoted(name), unquoted(kind));
    parse_numbers_into(list, params)?;
    let mf = match (kind, params.as_slice()) {
        ("trimf", &[a, b, c]) => Mf::Triangle { a, b, c },
        ("trapmf", &[a, b, c, d]) => Mf::Trapezoid { a, b, c, d },
        ("gaussmf", &[sd, mean]) => Mf::Gaussian { mean, sd },
        ("gbellmf", &[width, slope, center]) => Mf::Bell { center, width, slope },
        ("constant", &[value]) => Mf::Constant { value },
        ("linear", p) => Mf::Linear(LinearFn::new(p).ok_or_else(|| {
            format!(
                "MF `{name}`: linear takes [a1 … an c], one coefficient per input (at most {}) and the \
                 constant, found {} numbers",
                LINEAR_MAX_INPUTS,
                p.len()
            )
        })?),
        ("trimf" | "trapmf" | "gaussmf" | "gbellmf" | "constant", p) => {
            let want = match kind {
                "trimf" => "3 parameters [a b c]",
                "trapmf" => "4 parameters [a b c d]",
                "gaussmf" => "2 parameters [sd mean]",
                "constant" => "1 parameter [value]",
                _ => "3 parameters [width slope center]",
            };
            return Err(format!("MF `{name}`: {kind} takes {want}, found {}", p.len()));
        }
        _ => return Err(format!("MF `{name}`: membership type `{kind}` is not supported")),
    };
    let t = Term::new(name, mf);
    t.validate()?;
    Ok(t)
}

/// Rule lines handled by one task: a learned block's 28 561 rules parse on
/// every core.
const RULES_PER_TASK: usize = 4096;

/// The rules of `lines` (`(line number, text)`, comments stripped and
/// trimmed), in order; `fast` tries [`parse_rule_plain`] first. The error is
/// the first in file order: `(line, keyword, message)`.
fn parse_rules(
    lines: &[(usize, &str)],
    def: &EngineDef,
    fast: bool,
) -> Result<Vec<Rule>, (usize, String, String)> {
    use rayon::prelude::*;
    let n_terms_in: Vec<usize> = def.inputs.iter().map(|v| v.terms.len()).collect();
    let n_terms_out: Vec<usize> = def.outputs.iter().map(|v| v.terms.len()).collect();
    let chunk = |lines: &[(usize, &str)]| -> Result<Vec<Rule>, (usize, String, String)> {
        let mut numbers = (Vec::new(), Vec::new());
        let mut rules = Vec::with_capacity(lines.len());
        for &(ln, text) in lines {
            let plain =
                if fast { parse_rule_plain(text.as_bytes(), &n_terms_in, &n_terms_out) } else { None };
            match plain {
                Some(r) => rules.push(r),
                None => rules.push(parse_rule(text, def, &mut numbers).map_err(|(kw, m)| (ln, kw, m))?),
            }
        }
        Ok(rules)
    };
    if lines.len() <= RULES_PER_TASK {
        return chunk(lines);
    }
    let parts: Vec<_> = lines.par_chunks(RULES_PER_TASK).map(chunk).collect();
    let mut rules = Vec::with_capacity(lines.len());
    for part in parts {
        rules.extend(part?);
    }
    Ok(rules)
}

/// The common rule line, `i1 … iN, o1 … oM (w) : c` with plain decimal
/// indices (no `-`), each within its variable's terms, blanks between them
/// and `c` the digit 1 or 2: read byte by byte, without a float parse per
/// index. `None` for anything else, which [`parse_rule`] then reads (and words
/// the error of): both give the same rule for every line this accepts.
fn parse_rule_plain(line: &[u8], n_terms_in: &[usize], n_terms_out: &[usize]) -> Option<Rule> {
    let mut p = 0;
    let blank = |p: &mut usize| {
        while *p < line.len() && matches!(line[*p], b' ' | b'\t') {
            *p += 1;
        }
    };
    // An index: 1 to 9 digits, then a blank or the byte that ends the list.
    let index = |p: &mut usize, n: usize| -> Option<usize> {
        let start = *p;
        let mut k = 0usize;
        while *p < line.len() && line[*p].is_ascii_digit() {
            k = k * 10 + (line[*p] - b'0') as usize;
            *p += 1;
        }
        let len = *p - start;
        ((1..=9).contains(&len) && k <= n).then_some(k)
    };
    // One index per variable (`counts` its terms), each followed by a blank
    // or `end`; `push(variable, term)` for every nonzero index.
    let list = |p: &mut usize, counts: &[usize], end: u8, push: &mut dyn FnMut(usize, usize)| -> Option<()> {
        for (v, &n) in counts.iter().enumerate() {
            blank(p);
            let k = index(p, n)?;
            if *p < line.len() && !matches!(line[*p], b' ' | b'\t') && line[*p] != end {
                return None;
            }
            if k > 0 {
                push(v, k - 1);
            }
        }
        Some(())
    };
    let mut antecedent = Vec::with_capacity(n_terms_in.len());
    list(&mut p, n_terms_in, b',', &mut |input, term| {
        antecedent.push(Proposition { input, term, negated: false })
    })?;
    blank(&mut p);
    if line.get(p) != Some(&b',') {
        return None;
    }
    p += 1;
    let mut consequent = Vec::with_capacity(n_terms_out.len());
    list(&mut p, n_terms_out, b'(', &mut |output, term| consequent.push((output, term)))?;
    blank(&mut p);
    if line.get(p) != Some(&b'(') {
        return None;
    }
    let close = p + 1 + line[p + 1..].iter().position(|&b| b == b')')?;
    let weight = match &line[p + 1..close] {
        b"1.0" | b"1" => 1.0,
        w => parse_num(std::str::from_utf8(w).ok()?).ok()?,
    };
    if !(weight.is_finite() && weight >= 0.0) {
        return None;
    }
    p = close + 1;
    blank(&mut p);
    if line.get(p) != Some(&b':') {
        return None;
    }
    p += 1;
    blank(&mut p);
    let connective = match line.get(p..)? {
        b"1" => Connective::And,
        b"2" => Connective::Or,
        _ => return None,
    };
    Some(Rule { antecedent, connective, consequent, weight })
}

/// `i1 … iN, o1 … oM (w) : c`; errors return `(keyword, message)`.
/// `numbers` is scratch space for the two index lists.
fn parse_rule(
    text: &str,
    def: &EngineDef,
    numbers: &mut (Vec<f64>, Vec<f64>),
) -> Result<Rule, (String, String)> {
    let e = |kw: &str, m: String| (kw.to_string(), m);
    let (ante, rest) = text
        .split_once(',')
        .ok_or_else(|| e("rule", format!("expected `inputs, outputs (w) : c`, found `{text}`")))?;
    let (cons, rest) = rest.split_once('(').ok_or_else(|| e("rule", "missing `(weight)`".into()))?;
    let (w, conn) = rest.split_once(')').ok_or_else(|| e("rule", "missing `)`".into()))?;
    let conn =
        conn.trim().strip_prefix(':').ok_or_else(|| e("rule", "missing `: connective`".into()))?.trim();
    let connective = match parse_num(conn) {
        Ok(1.0) => Connective::And,
        Ok(2.0) => Connective::Or,
        _ => return Err(e("connective", format!("connective `{conn}` must be 1 (and) or 2 (or)"))),
    };
    let weight = parse_num(w).map_err(|m| e("weight", m))?;
    if !(weight.is_finite() && weight >= 0.0) {
        return Err(e("weight", format!("weight `{}` must be a finite number ≥ 0", w.trim())));
    }
    let nums = |s: &str, out: &mut Vec<f64>| -> Result<(), (String, String)> {
        out.clear();
        for t in s.split_whitespace() {
            out.push(parse_num(t).map_err(|m| e("rule", m))?);
        }
        Ok(())
    };
    let (a, c) = (&mut numbers.0, &mut numbers.1);
    nums(ante, a)?;
    nums(cons, c)?;
    if a.len() != def.inputs.len() {
        return Err(e("rule", format!("{} antecedent indices for {} inputs", a.len(), def.inputs.len())));
    }
    if c.len() != def.outputs.len() {
        return Err(e("rule", format!("{} consequent indices for {} outputs", c.len(), def.outputs.len())));
    }
    // `what` and `number` name the index in a message (formatted only then).
    let index = |x: f64, n: usize, what: &str, number: usize| -> Result<usize, (String, String)> {
        let k = x.abs();
        if k.fract() != 0.0 {
            return Err(e(
                "hedge",
                format!("{what} {number} index {x}: hedges (fractional indices) are not supported"),
            ));
        }
        let k = k as usize;
        if k > n {
            return Err(e("rule", format!("{what} {number} index {x} exceeds its {n} MFs")));
        }
        Ok(k)
    };
    let mut antecedent = Vec::with_capacity(a.len());
    for (i, &x) in a.iter().enumerate() {
        let k = index(x, def.inputs[i].terms.len(), "input", i + 1)?;
        if k > 0 {
            antecedent.push(Proposition { input: i, term: k - 1, negated: x < 0.0 });
        }
    }
    let mut consequent = Vec::with_capacity(c.len());
    for (o, &x) in c.iter().enumerate() {
        if x < 0.0 {
            return Err(e("rule", format!("negated consequent {x} is not supported")));
        }
        let k = index(x, def.outputs[o].terms.len(), "output", o + 1)?;
        if k > 0 {
            consequent.push((o, k - 1));
        }
    }
    Ok(Rule { antecedent, connective, consequent, weight })
}

fn mf_line(k: usize, t: &Term) -> Result<String, String> {
    if t.height != 1.0 {
        return Err(format!("term `{}`: heights other than 1 cannot be written to FIS", t.name));
    }
    if t.name.contains('\'') {
        return Err(format!("term name `{}` cannot be written to FIS", t.name));
    }
    let (kind, p) = match t.mf {
        Mf::Triangle { a, b, c } => ("trimf", vec![a, b, c]),
        Mf::Trapezoid { a, b, c, d } => ("trapmf", vec![a, b, c, d]),
        Mf::Gaussian { mean, sd } => ("gaussmf", vec![sd, mean]),
        Mf::Bell { center, width, slope } => ("gbellmf", vec![width, slope, center]),
        Mf::Constant { value } => ("constant", vec![value]),
        Mf::Linear(f) => ("linear", f.coefficients().to_vec()),
    };
    let p: Vec<String> = p.into_iter().map(fmt_num).collect();
    Ok(format!("MF{k}='{}':'{kind}',[{}]", t.name, p.join(" ")))
}

/// FIS (Version 2.0) text for `def`, numbers in shortest round-trip form.
/// Fails when the engine uses what FIS cannot say (per-output aggregation,
/// an input named twice in a rule, term heights).
pub fn to_string(def: &EngineDef) -> Result<String, String> {
    use std::fmt::Write;
    let agg = def.outputs[0].aggregation;
    if def.outputs.iter().any(|o| o.aggregation != agg) {
        return Err("outputs with different aggregation cannot be written to FIS".into());
    }
    if def.disjunction == SNorm::Sum {
        return Err("sum cannot be a FIS OrMethod".into());
    }
    let tn = |t: TNorm| if t == TNorm::Min { "min" } else { "prod" };
    let sn = |s: SNorm| match s {
        SNorm::Max => "max",
        SNorm::Probor => "probor",
        SNorm::Sum => "sum",
    };
    let sugeno = def.outputs[0].defuzz.is_sugeno();
    if def.outputs.iter().any(|o| o.defuzz.is_sugeno() != sugeno) {
        return Err("Mamdani and Takagi–Sugeno outputs cannot share one FIS".into());
    }
    // MATLAB's Sugeno systems always use prod implication and sum aggregation
    // (each fired rule contributes on its own to the weighted average).
    if sugeno && agg != SNorm::Sum {
        return Err("a Takagi–Sugeno FIS aggregates by sum (each rule on its own)".into());
    }
    let imp = if sugeno { TNorm::Prod } else { def.implication };
    let mut s = String::new();
    let _ = writeln!(s, "[System]");
    let _ = writeln!(s, "Name='{}'", def.name.replace('\'', ""));
    let _ = writeln!(s, "Type='{}'", if sugeno { "sugeno" } else { "mamdani" });
    let _ = writeln!(s, "Version=2.0");
    let _ = writeln!(s, "NumInputs={}", def.inputs.len());
    let _ = writeln!(s, "NumOutputs={}", def.outputs.len());
    let _ = writeln!(s, "NumRules={}", def.rules.len());
    let _ = writeln!(s, "AndMethod='{}'", tn(def.conjunction));
    let _ = writeln!(s, "OrMethod='{}'", sn(def.disjunction));
    let _ = writeln!(s, "ImpMethod='{}'", tn(imp));
    let _ = writeln!(s, "AggMethod='{}'", sn(agg));
    let _ = writeln!(s, "DefuzzMethod='{}'", if sugeno { "wtaver" } else { "centroid" });
    for (i, v) in def.inputs.iter().enumerate() {
        let _ = writeln!(s, "\n[Input{}]", i + 1);
        let _ = writeln!(s, "Name='{}'", v.name);
        let _ = writeln!(s, "Range=[{} {}]", fmt_num(v.min), fmt_num(v.max));
        let _ = writeln!(s, "NumMFs={}", v.terms.len());
        for (k, t) in v.terms.iter().enumerate() {
            let _ = writeln!(s, "{}", mf_line(k + 1, t)?);
        }
        if v.lock_range {
            let _ = writeln!(s, "{ITIRE_DIRECTIVE} LockRange=1");
        }
    }
    for (o, v) in def.outputs.iter().enumerate() {
        let _ = writeln!(s, "\n[Output{}]", o + 1);
        let _ = writeln!(s, "Name='{}'", v.name);
        let _ = writeln!(s, "Range=[{} {}]", fmt_num(v.min), fmt_num(v.max));
        let _ = writeln!(s, "NumMFs={}", v.terms.len());
        for (k, t) in v.terms.iter().enumerate() {
            let _ = writeln!(s, "{}", mf_line(k + 1, t)?);
        }
        // Settings MATLAB's format lacks, as comment directives, only when
        // they say something.
        if v.lock_range {
            let _ = writeln!(s, "{ITIRE_DIRECTIVE} LockRange=1");
        }
        let default = if v.no_rule == NoRule::MidRange { 0.5 * (v.min + v.max) } else { v.default };
        if !default.is_nan() {
            let _ = writeln!(s, "{ITIRE_DIRECTIVE} Default={}", fmt_num(default));
        }
        if v.no_rule == NoRule::HoldPrevious {
            let _ = writeln!(s, "{ITIRE_DIRECTIVE} LockPrevious=1");
        }
    }
    let _ = writeln!(s, "\n[Rules]");
    for (r, rule) in def.rules.iter().enumerate() {
        let mut ante = vec![0i64; def.inputs.len()];
        for p in &rule.antecedent {
            if ante[p.input] != 0 {
                return Err(format!("rule {}: input `{}` appears twice", r + 1, def.inputs[p.input].name));
            }
            let k = p.term as i64 + 1;
            ante[p.input] = if p.negated { -k } else { k };
        }
        let mut cons = vec![0i64; def.outputs.len()];
        for &(o, t) in &rule.consequent {
            if cons[o] != 0 {
                return Err(format!("rule {}: output `{}` appears twice", r + 1, def.outputs[o].name));
            }
            cons[o] = t as i64 + 1;
        }
        let join = |v: &[i64]| v.iter().map(|k| k.to_string()).collect::<Vec<_>>().join(" ");
        let c = if rule.connective == Connective::And { 1 } else { 2 };
        let _ = writeln!(s, "{}, {} ({}) : {c}", join(&ante), join(&cons), fmt_num(rule.weight));
    }
    Ok(s)
}
