//! FuzzyLite Language (`.fll`, fuzzylite 6) import and export, for the subset
//! our engine evaluates: one rule block, Triangle / Trapezoid / Gaussian / Bell
//! terms, Minimum / AlgebraicProduct, Maximum / AlgebraicSum / UnboundedSum,
//! `Centroid N`, flat `and`-only or `or`-only antecedents with `not`, and
//! zero-order Takagi–Sugeno outputs (`Constant` terms, `WeightedAverage`).
//! Anything else is an error naming the file, line and keyword.

use std::path::Path;

use super::fmt_num;
use super::model::{
    Connective, Defuzz, EngineDef, InputVariable, NoRule, OutputVariable, Proposition, Rule, SNorm, TNorm,
    check_range,
};
use super::terms::{LINEAR_MAX_INPUTS, LinearFn, Mf, Term};
use crate::error::InputError;

/// fuzzylite 6's default integral resolution (`Centroid` without a number).
pub const FUZZYLITE_DEFAULT_RESOLUTION: usize = 100;

enum Section {
    None,
    Engine,
    Input(usize),
    Output(usize),
    RuleBlock,
}

/// Parses FLL text; `file` is only used in error messages.
pub fn parse(text: &str, file: &Path) -> Result<EngineDef, InputError> {
    let err = |line: usize, key: &str, msg: String| InputError::new(file, msg).at_line(line).field(key);
    let mut def = EngineDef {
        name: String::new(),
        inputs: Vec::new(),
        outputs: Vec::new(),
        rules: Vec::new(),
        conjunction: TNorm::Min,
        disjunction: SNorm::Max,
        implication: TNorm::Min,
    };
    let mut section = Section::None;
    let mut rule_lines: Vec<(usize, String)> = Vec::new();
    let mut rule_blocks = 0;
    let mut have_implication = false;
    // Per output: the line of its `defuzzifier:` (else of its header).
    let mut defuzz_lines: Vec<usize> = Vec::new();
    for (idx, raw) in crate::error::text_lines(text).enumerate() {
        let ln = idx + 1;
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let Some((key, value)) = line.split_once(':') else {
            return Err(err(ln, line, format!("expected `key: value`, found `{line}`")));
        };
        let (key, value) = (key.trim(), value.trim());
        match key {
            "Engine" => {
                def.name = value.to_string();
                section = Section::Engine;
                continue;
            }
            "InputVariable" | "OutputVariable"
                if def.inputs.iter().any(|v| v.name == value)
                    || def.outputs.iter().any(|v| v.name == value) =>
            {
                return Err(err(ln, key, format!("variable name `{value}` is used twice")));
            }
            "InputVariable" => {
                def.inputs.push(InputVariable {
                    name: value.to_string(),
                    min: f64::NAN,
                    max: f64::NAN,
                    lock_range: false,
                    terms: Vec::new(),
                });
                section = Section::Input(def.inputs.len() - 1);
                continue;
            }
            "OutputVariable" => {
                def.outputs.push(OutputVariable {
                    name: value.to_string(),
                    min: f64::NAN,
                    max: f64::NAN,
                    lock_range: false,
                    terms: Vec::new(),
                    aggregation: SNorm::Max,
                    defuzz: Defuzz::Midpoint(FUZZYLITE_DEFAULT_RESOLUTION),
                    no_rule: NoRule::Default,
                    default: f64::NAN,
                });
                section = Section::Output(def.outputs.len() - 1);
                defuzz_lines.push(ln);
                continue;
            }
            "RuleBlock" => {
                rule_blocks += 1;
                if rule_blocks > 1 {
                    return Err(err(ln, key, "more than one RuleBlock is not supported".into()));
                }
                section = Section::RuleBlock;
                continue;
            }
            "description" => continue,
            _ => {}
        }
        match section {
            Section::None => return Err(err(ln, key, format!("`{key}` before any block"))),
            Section::Engine => return Err(err(ln, key, format!("unknown Engine key `{key}`"))),
            Section::Input(i) => {
                let v = &mut def.inputs[i];
                match key {
                    "enabled" => require_enabled(value).map_err(|m| err(ln, key, m))?,
                    "range" => (v.min, v.max) = parse_range(value).map_err(|m| err(ln, key, m))?,
                    "lock-range" => v.lock_range = parse_bool(value).map_err(|m| err(ln, key, m))?,
                    "term" => v.terms.push(parse_term(value).map_err(|m| err(ln, key, m))?),
                    _ => return Err(err(ln, key, format!("unknown InputVariable key `{key}`"))),
                }
            }
            Section::Output(o) => {
                let v = &mut def.outputs[o];
                match key {
                    "enabled" => require_enabled(value).map_err(|m| err(ln, key, m))?,
                    "range" => (v.min, v.max) = parse_range(value).map_err(|m| err(ln, key, m))?,
                    "lock-range" => v.lock_range = parse_bool(value).map_err(|m| err(ln, key, m))?,
                    "term" => v.terms.push(parse_term(value).map_err(|m| err(ln, key, m))?),
                    "aggregation" | "accumulation" => {
                        v.aggregation = parse_snorm(value, false).map_err(|m| err(ln, key, m))?
                    }
                    "defuzzifier" => {
                        v.defuzz = parse_defuzzifier(value).map_err(|m| err(ln, key, m))?;
                        defuzz_lines[o] = ln;
                    }
                    "default" => v.default = parse_num(value).map_err(|m| err(ln, key, m))?,
                    "lock-previous" | "lock-valid" => {
                        let hold = parse_bool(value).map_err(|m| err(ln, key, m))?;
                        v.no_rule = if hold { NoRule::HoldPrevious } else { NoRule::Default };
                    }
                    _ => return Err(err(ln, key, format!("unknown OutputVariable key `{key}`"))),
                }
            }
            Section::RuleBlock => match key {
                "enabled" => require_enabled(value).map_err(|m| err(ln, key, m))?,
                "conjunction" => def.conjunction = parse_tnorm(value, true).map_err(|m| err(ln, key, m))?,
                "disjunction" => def.disjunction = parse_snorm(value, true).map_err(|m| err(ln, key, m))?,
                "implication" => {
                    def.implication = parse_tnorm(value, false).map_err(|m| err(ln, key, m))?;
                    have_implication = true;
                }
                // fuzzylite 6: activation method; fuzzylite 5: the implication T-norm.
                "activation" => {
                    if value.is_empty() || value == "General" {
                    } else if let (false, Ok(t)) = (have_implication, parse_tnorm(value, false)) {
                        def.implication = t;
                    } else {
                        return Err(err(
                            ln,
                            key,
                            format!("activation `{value}` is not supported (only General)"),
                        ));
                    }
                }
                "rule" => rule_lines.push((ln, value.to_string())),
                _ => return Err(err(ln, key, format!("unknown RuleBlock key `{key}`"))),
            },
        }
    }
    for (i, v) in def.inputs.iter().enumerate() {
        if v.min.is_nan() {
            return Err(
                InputError::new(file, format!("input `{}` (#{}) has no range", v.name, i + 1)).field("range")
            );
        }
    }
    for (v, &ln) in def.outputs.iter().zip(&defuzz_lines) {
        if v.min.is_nan() {
            return Err(InputError::new(file, format!("output `{}` has no range", v.name)).field("range"));
        }
        let sugeno = v.defuzz.is_sugeno();
        if let Some(t) = v.terms.iter().find(|t| t.mf.is_sugeno() != sugeno) {
            let msg = if sugeno {
                format!(
                    "output `{}`: WeightedAverage needs Constant or Linear terms, `{}` is neither",
                    v.name, t.name
                )
            } else {
                format!(
                    "output `{}`: term `{}` (Constant or Linear) needs the WeightedAverage defuzzifier",
                    v.name, t.name
                )
            };
            return Err(err(ln, "defuzzifier", msg));
        }
    }
    for (ln, text) in rule_lines {
        def.rules.push(parse_rule(&text, &def).map_err(|(kw, m)| err(ln, &kw, m))?);
    }
    def.validate().map_err(|m| InputError::new(file, m))?;
    Ok(def)
}

/// Reads and parses an `.fll` file.
pub fn read(path: &Path) -> crate::Result<EngineDef> {
    let text = crate::error::read_input(path)?;
    Ok(parse(&text, path)?)
}

fn require_enabled(v: &str) -> Result<(), String> {
    match parse_bool(v)? {
        true => Ok(()),
        false => Err("disabled variables / rule blocks are not supported".into()),
    }
}

fn parse_bool(v: &str) -> Result<bool, String> {
    match v {
        "true" => Ok(true),
        "false" => Ok(false),
        _ => Err(format!("expected true or false, found `{v}`")),
    }
}

pub(crate) fn parse_num(v: &str) -> Result<f64, String> {
    v.trim().parse::<f64>().map_err(|_| format!("`{v}` is not a number"))
}

fn parse_range(v: &str) -> Result<(f64, f64), String> {
    let nums: Vec<&str> = v.split_whitespace().collect();
    if nums.len() != 2 {
        return Err(format!("expected `min max`, found `{v}`"));
    }
    let (min, max) = (parse_num(nums[0])?, parse_num(nums[1])?);
    check_range(min, max).map(|()| (min, max))
}

fn parse_tnorm(v: &str, allow_none: bool) -> Result<TNorm, String> {
    match v {
        "Minimum" => Ok(TNorm::Min),
        "AlgebraicProduct" => Ok(TNorm::Prod),
        // `none` appears when no rule uses the operator; any value is then equivalent.
        "none" | "" if allow_none => Ok(TNorm::Min),
        _ => Err(format!("T-norm `{v}` is not supported (Minimum, AlgebraicProduct)")),
    }
}

fn parse_snorm(v: &str, disjunction: bool) -> Result<SNorm, String> {
    match v {
        "Maximum" => Ok(SNorm::Max),
        "AlgebraicSum" => Ok(SNorm::Probor),
        "UnboundedSum" if !disjunction => Ok(SNorm::Sum),
        "none" | "" if disjunction => Ok(SNorm::Max),
        _ if disjunction => Err(format!("S-norm `{v}` is not supported (Maximum, AlgebraicSum)")),
        _ => Err(format!("S-norm `{v}` is not supported (Maximum, AlgebraicSum, UnboundedSum)")),
    }
}

fn parse_defuzzifier(v: &str) -> Result<Defuzz, String> {
    let parts: Vec<&str> = v.split_whitespace().collect();
    match parts.as_slice() {
        ["Centroid"] => Ok(Defuzz::Midpoint(FUZZYLITE_DEFAULT_RESOLUTION)),
        ["Centroid", n] => {
            Defuzz::parse_resolution(n, 1).map(Defuzz::Midpoint).map_err(|m| format!("Centroid {m}"))
        }
        ["WeightedAverage"] | ["WeightedAverage", "Automatic" | "TakagiSugeno"] => {
            Ok(Defuzz::WeightedAverage)
        }
        _ => Err(format!(
            "defuzzifier `{v}` is not supported (only Centroid [resolution] or WeightedAverage [TakagiSugeno])"
        )),
    }
}

fn parse_term(v: &str) -> Result<Term, String> {
    let parts: Vec<&str> = v.split_whitespace().collect();
    if parts.len() < 2 {
        return Err(format!("expected `name Class parameters…`, found `{v}`"));
    }
    let (name, class) = (parts[0], parts[1]);
    let p: Vec<f64> = parts[2..].iter().map(|s| parse_num(s)).collect::<Result<_, _>>()?;
    let (n, mf) = match (class, p.len()) {
        ("Triangle", 3 | 4) => (3, Mf::Triangle { a: p[0], b: p[1], c: p[2] }),
        ("Trapezoid", 4 | 5) => (4, Mf::Trapezoid { a: p[0], b: p[1], c: p[2], d: p[3] }),
        ("Gaussian", 2 | 3) => (2, Mf::Gaussian { mean: p[0], sd: p[1] }),
        ("Bell", 3 | 4) => (3, Mf::Bell { center: p[0], width: p[1], slope: p[2] }),
        ("Constant", 1) => (1, Mf::Constant { value: p[0] }),
        ("Constant", k) => {
            return Err(format!("term `{name}`: Constant takes 1 parameter (value), found {k}"));
        }
        ("Linear", k) => (
            k,
            Mf::Linear(LinearFn::new(&p).ok_or_else(|| {
                format!(
                    "term `{name}`: Linear takes one coefficient per input (at most {LINEAR_MAX_INPUTS}) and \
                     the constant, found {k} numbers"
                )
            })?),
        ),
        ("Triangle" | "Trapezoid" | "Gaussian" | "Bell", k) => {
            let want = match class {
                "Triangle" => "3 parameters (a b c)",
                "Trapezoid" => "4 parameters (a b c d)",
                "Gaussian" => "2 parameters (mean sd)",
                _ => "3 parameters (center width slope)",
            };
            return Err(format!("term `{name}`: {class} takes {want} and an optional height, found {k}"));
        }
        _ => return Err(format!("term `{name}`: term class `{class}` is not supported")),
    };
    let mut term = Term::new(name, mf);
    if p.len() > n {
        term.height = p[n];
    }
    term.validate()?;
    Ok(term)
}

/// `if a is [not] t (and|or) … then y is t (and z is u)* [with w]`.
/// Errors return `(keyword, message)`.
fn parse_rule(text: &str, def: &EngineDef) -> Result<Rule, (String, String)> {
    let e = |kw: &str, m: String| (kw.to_string(), m);
    let tok: Vec<&str> = text.split_whitespace().collect();
    if tok.first() != Some(&"if") {
        return Err(e("rule", format!("a rule starts with `if`: `{text}`")));
    }
    if let Some(t) = tok.iter().find(|t| t.contains('(') || t.contains(')')) {
        return Err(e(t, "parenthesised antecedents are not supported".into()));
    }
    let then = tok.iter().position(|&t| t == "then").ok_or_else(|| e("rule", "missing `then`".into()))?;
    let mut antecedent = Vec::new();
    let mut connective: Option<Connective> = None;
    let mut i = 1;
    loop {
        // var is [not] term
        let var = *tok.get(i).filter(|_| i < then).ok_or_else(|| e("if", "empty proposition".into()))?;
        let input = def.inputs.iter().position(|v| v.name == var).ok_or_else(|| {
            let what = if def.outputs.iter().any(|v| v.name == var) { "an output" } else { "unknown" };
            e(var, format!("antecedent variable `{var}` is {what}, not an input"))
        })?;
        if tok.get(i + 1) != Some(&"is") {
            return Err(e(var, format!("expected `{var} is …`")));
        }
        i += 2;
        let mut negated = false;
        while i < then {
            match tok[i] {
                "not" => negated = !negated,
                h @ ("very" | "somewhat" | "extremely" | "seldom" | "any") => {
                    return Err(e(h, format!("hedge `{h}` is not supported (only `not`)")));
                }
                _ => break,
            }
            i += 1;
        }
        let tname = *tok.get(i).filter(|_| i < then).ok_or_else(|| e(var, "missing term".into()))?;
        let term = def.inputs[input]
            .terms
            .iter()
            .position(|t| t.name == tname)
            .ok_or_else(|| e(tname, format!("input `{var}` has no term `{tname}`")))?;
        antecedent.push(Proposition { input, term, negated });
        i += 1;
        if i == then {
            break;
        }
        let c = match tok[i] {
            "and" => Connective::And,
            "or" => Connective::Or,
            t => return Err(e(t, format!("expected `and`, `or` or `then`, found `{t}`"))),
        };
        if connective.is_some_and(|prev| prev != c) {
            return Err(e(tok[i], "mixing `and` and `or` in one rule is not supported".into()));
        }
        connective = Some(c);
        i += 1;
    }
    // Consequent.
    let mut consequent = Vec::new();
    let mut weight = 1.0;
    i = then + 1;
    loop {
        let var = *tok.get(i).ok_or_else(|| e("then", "empty consequent".into()))?;
        let output = def
            .outputs
            .iter()
            .position(|v| v.name == var)
            .ok_or_else(|| e(var, format!("consequent variable `{var}` is not an output")))?;
        if tok.get(i + 1) != Some(&"is") {
            return Err(e(var, format!("expected `{var} is …`")));
        }
        let tname = *tok.get(i + 2).ok_or_else(|| e(var, "missing term".into()))?;
        if matches!(tname, "not" | "very" | "somewhat" | "extremely" | "seldom" | "any") {
            return Err(e(tname, format!("hedge `{tname}` in a consequent is not supported")));
        }
        let term = def.outputs[output]
            .terms
            .iter()
            .position(|t| t.name == tname)
            .ok_or_else(|| e(tname, format!("output `{var}` has no term `{tname}`")))?;
        consequent.push((output, term));
        i += 3;
        match tok.get(i) {
            None => break,
            Some(&"and") => i += 1,
            Some(&"with") => {
                let w = tok.get(i + 1).ok_or_else(|| e("with", "missing weight".into()))?;
                weight = parse_num(w).map_err(|m| e("with", m))?;
                if !(weight.is_finite() && weight >= 0.0) {
                    return Err(e("with", format!("weight `{w}` must be a finite number ≥ 0")));
                }
                if tok.len() > i + 2 {
                    return Err(e(tok[i + 2], "unexpected text after the weight".into()));
                }
                break;
            }
            Some(t) => return Err(e(t, format!("expected `and`, `with` or end of rule, found `{t}`"))),
        }
    }
    Ok(Rule { antecedent, connective: connective.unwrap_or(Connective::And), consequent, weight })
}

fn term_line(t: &Term) -> String {
    let p: Vec<f64> = match t.mf {
        Mf::Triangle { a, b, c } => vec![a, b, c],
        Mf::Trapezoid { a, b, c, d } => vec![a, b, c, d],
        Mf::Gaussian { mean, sd } => vec![mean, sd],
        Mf::Bell { center, width, slope } => vec![center, width, slope],
        Mf::Constant { value } => vec![value],
        Mf::Linear(f) => f.coefficients().to_vec(),
    };
    let class = match t.mf {
        Mf::Triangle { .. } => "Triangle",
        Mf::Trapezoid { .. } => "Trapezoid",
        Mf::Gaussian { .. } => "Gaussian",
        Mf::Bell { .. } => "Bell",
        Mf::Constant { .. } => "Constant",
        Mf::Linear(_) => "Linear",
    };
    let mut s = format!("  term: {} {class}", t.name);
    for v in p {
        s.push(' ');
        s.push_str(&fmt_num(v));
    }
    if t.height != 1.0 {
        s.push(' ');
        s.push_str(&fmt_num(t.height));
    }
    s
}

fn check_name(what: &str, name: &str, allow_empty: bool) -> Result<(), String> {
    let bad = name.chars().any(|c| c.is_whitespace() || c == '#' || c == ':' || c == '(' || c == ')');
    if bad || (!allow_empty && name.is_empty()) {
        return Err(format!("{what} name `{name}` cannot be written to FLL"));
    }
    Ok(())
}

/// FLL text for `def`. Numbers use the shortest round-trip representation
/// (lossless). `Midpoint(N)` outputs are written as `Centroid N`; `Exact` and
/// `Discrete` outputs, which FLL cannot express, as `Centroid resolution`.
/// The MATLAB mid-range policy is written as `default: (min+max)/2`.
pub fn to_string(def: &EngineDef, resolution: usize) -> Result<String, String> {
    use std::fmt::Write;
    check_name("engine", &def.name, true)?;
    let mut s = String::new();
    let _ = writeln!(s, "Engine: {}", def.name);
    for v in &def.inputs {
        check_name("variable", &v.name, false)?;
        let _ = writeln!(s, "InputVariable: {}", v.name);
        let _ = writeln!(s, "  enabled: true");
        let _ = writeln!(s, "  range: {} {}", fmt_num(v.min), fmt_num(v.max));
        let _ = writeln!(s, "  lock-range: {}", v.lock_range);
        for t in &v.terms {
            check_name("term", &t.name, false)?;
            let _ = writeln!(s, "{}", term_line(t));
        }
    }
    for v in &def.outputs {
        check_name("variable", &v.name, false)?;
        let _ = writeln!(s, "OutputVariable: {}", v.name);
        let _ = writeln!(s, "  enabled: true");
        let _ = writeln!(s, "  range: {} {}", fmt_num(v.min), fmt_num(v.max));
        let _ = writeln!(s, "  lock-range: {}", v.lock_range);
        let agg = match v.aggregation {
            SNorm::Max => "Maximum",
            SNorm::Probor => "AlgebraicSum",
            SNorm::Sum => "UnboundedSum",
        };
        let _ = writeln!(s, "  aggregation: {agg}");
        match v.defuzz {
            Defuzz::WeightedAverage => {
                let _ = writeln!(s, "  defuzzifier: WeightedAverage TakagiSugeno");
            }
            Defuzz::Midpoint(n) => {
                let _ = writeln!(s, "  defuzzifier: Centroid {n}");
            }
            Defuzz::Exact | Defuzz::Discrete(_) => {
                let _ = writeln!(s, "  defuzzifier: Centroid {resolution}");
            }
        }
        let (default, hold) = match v.no_rule {
            NoRule::Default => (v.default, false),
            NoRule::HoldPrevious => (v.default, true),
            NoRule::MidRange => (0.5 * (v.min + v.max), false),
        };
        let _ = writeln!(s, "  default: {}", fmt_num(default));
        let _ = writeln!(s, "  lock-previous: {hold}");
        for t in &v.terms {
            check_name("term", &t.name, false)?;
            let _ = writeln!(s, "{}", term_line(t));
        }
    }
    let _ = writeln!(s, "RuleBlock: rules");
    let _ = writeln!(s, "  enabled: true");
    let tn = |t: TNorm| if t == TNorm::Min { "Minimum" } else { "AlgebraicProduct" };
    let _ = writeln!(s, "  conjunction: {}", tn(def.conjunction));
    let disj = if def.disjunction == SNorm::Probor { "AlgebraicSum" } else { "Maximum" };
    if def.disjunction == SNorm::Sum {
        return Err("UnboundedSum cannot be a rule-block disjunction".into());
    }
    let _ = writeln!(s, "  disjunction: {disj}");
    let _ = writeln!(s, "  implication: {}", tn(def.implication));
    let _ = writeln!(s, "  activation: General");
    for r in &def.rules {
        let conn = if r.connective == Connective::And { " and " } else { " or " };
        let ante: Vec<String> = r
            .antecedent
            .iter()
            .map(|p| {
                let v = &def.inputs[p.input];
                let not = if p.negated { "not " } else { "" };
                format!("{} is {not}{}", v.name, v.terms[p.term].name)
            })
            .collect();
        let cons: Vec<String> = r
            .consequent
            .iter()
            .map(|&(o, t)| format!("{} is {}", def.outputs[o].name, def.outputs[o].terms[t].name))
            .collect();
        let _ = write!(s, "  rule: if {} then {}", ante.join(conn), cons.join(" and "));
        if r.weight != 1.0 {
            let _ = write!(s, " with {}", fmt_num(r.weight));
        }
        s.push('\n');
    }
    Ok(s)
}
