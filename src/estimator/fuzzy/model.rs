//! The plain-data description of a Mamdani system (what `.fis` / `.fll` files
//! hold). `Engine::new` validates and compiles it for fast evaluation.

use super::terms::{Mf, Term};

/// Conjunction / implication operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TNorm {
    /// `min(a, b)` (MATLAB `min`, fuzzylite `Minimum`).
    Min,
    /// `a·b` (MATLAB `prod`, fuzzylite `AlgebraicProduct`).
    Prod,
}

impl TNorm {
    #[inline]
    pub fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            // Degrees are never NaN here (NaN inputs fire nothing), so a plain
            // select (one `minsd`) replaces `f64::min`'s NaN handling.
            TNorm::Min => {
                if b < a {
                    b
                } else {
                    a
                }
            }
            TNorm::Prod => a * b,
        }
    }
}

/// Disjunction / aggregation operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SNorm {
    /// `max(a, b)` (MATLAB `max`, fuzzylite `Maximum`).
    Max,
    /// `a + b − a·b` (MATLAB `probor`, fuzzylite `AlgebraicSum`).
    Probor,
    /// `a + b` (MATLAB `sum`, fuzzylite `UnboundedSum`); aggregation only.
    Sum,
}

impl SNorm {
    #[inline]
    pub fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            SNorm::Max => {
                if b > a {
                    b
                } else {
                    a
                }
            }
            SNorm::Probor => a + b - a * b,
            SNorm::Sum => a + b,
        }
    }
}

/// How an output's aggregated fuzzy set becomes a number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Defuzz {
    /// Analytic centroid of the piecewise-linear aggregate over the output range
    /// (piecewise-polynomial with exact Gauss–Legendre for probor aggregation).
    /// Needs triangular / trapezoidal output terms.
    Exact,
    /// fuzzylite 6 compatibility: `N` samples at `min + (i + ½)·(max − min)/N`,
    /// and, as in fuzzylite, a rule whose degree is below 1e-6 does not fire.
    Midpoint(usize),
    /// MATLAB's rule: `N` samples from `min` to `max`, endpoints included (N = 101).
    Discrete(usize),
    /// Zero-order Takagi–Sugeno: `Σ wᵣ·zᵣ / Σ wᵣ` over the fired rules, `wᵣ` the
    /// rule's weight times its antecedent degree and `zᵣ` its constant term
    /// (MATLAB `wtaver`, fuzzylite `WeightedAverage`). Exact in every tool:
    /// there is nothing to sample. Needs constant output terms.
    WeightedAverage,
}

impl Defuzz {
    /// MATLAB's default `NumSamplePoints`.
    pub const MATLAB: Defuzz = Defuzz::Discrete(101);

    /// The most samples a sampled centroid may take: each costs every
    /// output term once per inference (fuzzylite's default is 100).
    pub const MAX_RESOLUTION: usize = 100_000;

    /// A resolution `v` as text: an integer in `min ..= MAX_RESOLUTION`.
    pub fn parse_resolution(v: &str, min: usize) -> Result<usize, String> {
        match v.trim().parse::<usize>() {
            Ok(n) if (min..=Self::MAX_RESOLUTION).contains(&n) => Ok(n),
            _ => Err(format!(
                "resolution `{}`: expected an integer {min} ..= {}",
                v.trim(),
                Self::MAX_RESOLUTION
            )),
        }
    }

    /// True for the Takagi–Sugeno weighted average (constant terms).
    pub fn is_sugeno(self) -> bool {
        self == Defuzz::WeightedAverage
    }

    /// Parses `exact`, `midpoint:N`, `matlab` or `discrete:N`.
    pub fn parse(s: &str) -> Result<Defuzz, String> {
        let s = s.trim();
        let n = |v: &str, min: usize| Self::parse_resolution(v, min).map_err(|m| format!("`{s}`: {m}"));
        match s.split_once(':') {
            None if s.eq_ignore_ascii_case("exact") => Ok(Defuzz::Exact),
            None if s.eq_ignore_ascii_case("matlab") => Ok(Defuzz::MATLAB),
            Some((k, v)) if k.eq_ignore_ascii_case("midpoint") => Ok(Defuzz::Midpoint(n(v, 1)?)),
            Some((k, v)) if k.eq_ignore_ascii_case("discrete") => Ok(Defuzz::Discrete(n(v, 2)?)),
            _ => Err(format!("unknown defuzzifier `{s}` (expected exact, midpoint:N, matlab or discrete:N)")),
        }
    }
}

/// What an output reports when no rule fired (aggregated area is zero).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NoRule {
    /// The output's `default` value (NaN by default: fuzzylite's behaviour).
    Default,
    /// The last valid value of this output (fuzzylite `lock-previous`); the
    /// `default` value until one exists. The state lives in the `Scratch`.
    HoldPrevious,
    /// `(min + max) / 2` (MATLAB's behaviour).
    MidRange,
}

#[derive(Debug, Clone, PartialEq)]
pub struct InputVariable {
    pub name: String,
    pub min: f64,
    pub max: f64,
    /// Clamp the input to `[min, max]` before fuzzification (fuzzylite `lock-range`).
    pub lock_range: bool,
    pub terms: Vec<Term>,
}

#[derive(Debug, Clone)]
pub struct OutputVariable {
    pub name: String,
    pub min: f64,
    pub max: f64,
    /// Clamp the defuzzified value to `[min, max]`.
    pub lock_range: bool,
    pub terms: Vec<Term>,
    pub aggregation: SNorm,
    pub defuzz: Defuzz,
    pub no_rule: NoRule,
    /// Value for `NoRule::Default` (and `HoldPrevious` before any valid value).
    pub default: f64,
}

/// Field-wise, with NaN defaults equal to each other (the usual NaN default
/// would otherwise make no engine equal to itself).
impl PartialEq for OutputVariable {
    fn eq(&self, o: &Self) -> bool {
        self.name == o.name
            && self.min == o.min
            && self.max == o.max
            && self.lock_range == o.lock_range
            && self.terms == o.terms
            && self.aggregation == o.aggregation
            && self.defuzz == o.defuzz
            && self.no_rule == o.no_rule
            && (self.default == o.default || (self.default.is_nan() && o.default.is_nan()))
    }
}

/// `input is [not] term`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Proposition {
    pub input: usize,
    pub term: usize,
    pub negated: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Connective {
    And,
    Or,
}

/// `if p1 <conn> p2 … then out_j is term_j … with weight`. An input absent from
/// the antecedent is "don't care".
#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    pub antecedent: Vec<Proposition>,
    pub connective: Connective,
    /// `(output index, term index)`.
    pub consequent: Vec<(usize, usize)>,
    pub weight: f64,
}

impl Rule {
    /// A complete AND rule: `terms[i]` is the term of input `i`.
    pub fn grid(terms: &[usize], output: usize, out_term: usize, weight: f64) -> Rule {
        Rule {
            antecedent: terms
                .iter()
                .enumerate()
                .map(|(input, &term)| Proposition { input, term, negated: false })
                .collect(),
            connective: Connective::And,
            consequent: vec![(output, out_term)],
            weight,
        }
    }
}

/// A whole single-rule-block Mamdani system.
#[derive(Debug, Clone, PartialEq)]
pub struct EngineDef {
    pub name: String,
    pub inputs: Vec<InputVariable>,
    pub outputs: Vec<OutputVariable>,
    pub rules: Vec<Rule>,
    pub conjunction: TNorm,
    pub disjunction: SNorm,
    pub implication: TNorm,
}

impl EngineDef {
    /// Sets the defuzzifier of every Mamdani output. A Takagi–Sugeno output
    /// keeps its weighted average: it has no other defuzzifier, and every
    /// tool computes it the same way.
    pub fn set_defuzz(&mut self, d: Defuzz) {
        for o in self.outputs.iter_mut().filter(|o| !o.defuzz.is_sugeno()) {
            o.defuzz = d;
        }
    }

    /// Sets the no-rule policy of every output (`default` is kept unless given).
    pub fn set_no_rule(&mut self, policy: NoRule, default: Option<f64>) {
        for o in &mut self.outputs {
            o.no_rule = policy;
            if let Some(v) = default {
                o.default = v;
            }
        }
    }

    /// Structural checks; the message names the offending item.
    pub fn validate(&self) -> Result<(), String> {
        if self.inputs.is_empty() || self.outputs.is_empty() {
            return Err("an engine needs at least one input and one output".into());
        }
        let mut names: Vec<&str> = Vec::new();
        let ranged = |name: &str, min: f64, max: f64| {
            check_range(min, max).map_err(|e| format!("variable `{name}`: {e}"))
        };
        for v in &self.inputs {
            ranged(&v.name, v.min, v.max)?;
            check_terms(&v.name, &v.terms)?;
            if let Some(t) = v.terms.iter().find(|t| t.mf.is_sugeno()) {
                return Err(format!(
                    "input `{}`: term `{}` is a constant or linear (those are Takagi–Sugeno output terms)",
                    v.name, t.name
                ));
            }
            names.push(&v.name);
        }
        for v in &self.outputs {
            ranged(&v.name, v.min, v.max)?;
            check_terms(&v.name, &v.terms)?;
            names.push(&v.name);
            let constant = |t: &&Term| t.mf.is_sugeno();
            if v.defuzz.is_sugeno() {
                if let Some(t) = v.terms.iter().find(|t| !constant(t)) {
                    return Err(format!(
                        "output `{}`: the weighted average (Takagi–Sugeno) needs constant or linear terms, \
                         `{}` is neither",
                        v.name, t.name
                    ));
                }
                let n = self.inputs.len();
                for t in &v.terms {
                    if let Mf::Linear(f) = t.mf
                        && f.n_inputs() != n
                    {
                        return Err(format!(
                            "output `{}`: linear term `{}` has {} coefficients, expected {} (one per input, \
                             then the constant)",
                            v.name,
                            t.name,
                            f.coefficients().len(),
                            n + 1
                        ));
                    }
                }
            } else if let Some(t) = v.terms.iter().find(constant) {
                return Err(format!(
                    "output `{}`: term `{}` (constant or linear) needs the weighted-average defuzzifier \
                     (Takagi–Sugeno)",
                    v.name, t.name
                ));
            }
            match v.defuzz {
                Defuzz::Exact => {
                    if let Some(t) = v.terms.iter().find(|t| !t.mf.is_piecewise_linear()) {
                        return Err(format!(
                            "output `{}`: exact centroid needs triangular/trapezoidal terms, `{}` is not \
                             (use midpoint:N or matlab)",
                            v.name, t.name
                        ));
                    }
                }
                Defuzz::Midpoint(n) if n < 1 => return Err(format!("output `{}`: resolution 0", v.name)),
                Defuzz::Discrete(n) if n < 2 => {
                    return Err(format!("output `{}`: discrete needs ≥ 2 points", v.name));
                }
                Defuzz::Midpoint(n) | Defuzz::Discrete(n) if n > Defuzz::MAX_RESOLUTION => {
                    return Err(format!(
                        "output `{}`: resolution {n} is above the most, {}",
                        v.name,
                        Defuzz::MAX_RESOLUTION
                    ));
                }
                _ => {}
            }
            if v.default.is_infinite() {
                return Err(format!("output `{}`: default value must be finite or NaN", v.name));
            }
        }
        let mut sorted = names.clone();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return Err(format!("variable name `{}` is used twice", w[0]));
        }
        for (r, rule) in self.rules.iter().enumerate() {
            let n = r + 1;
            if rule.antecedent.is_empty() {
                return Err(format!("rule {n}: empty antecedent"));
            }
            if rule.consequent.is_empty() {
                return Err(format!("rule {n}: no consequent"));
            }
            if !(rule.weight.is_finite() && rule.weight >= 0.0) {
                return Err(format!("rule {n}: weight {} must be finite and ≥ 0", rule.weight));
            }
            for p in &rule.antecedent {
                let v =
                    self.inputs.get(p.input).ok_or_else(|| format!("rule {n}: input {} missing", p.input))?;
                if p.term >= v.terms.len() {
                    return Err(format!("rule {n}: input `{}` has no term {}", v.name, p.term + 1));
                }
            }
            for &(o, t) in &rule.consequent {
                let v = self.outputs.get(o).ok_or_else(|| format!("rule {n}: output {o} missing"))?;
                if t >= v.terms.len() {
                    return Err(format!("rule {n}: output `{}` has no term {}", v.name, t + 1));
                }
            }
        }
        Ok(())
    }
}

/// A variable's range: finite, `min < max` (the file readers check it at
/// its line too).
pub fn check_range(min: f64, max: f64) -> Result<(), String> {
    if min.is_finite() && max.is_finite() && min < max {
        Ok(())
    } else {
        Err(format!("range [{min}, {max}]: expected two finite numbers with min < max"))
    }
}

fn check_terms(var: &str, terms: &[Term]) -> Result<(), String> {
    if terms.is_empty() {
        return Err(format!("variable `{var}` has no terms"));
    }
    // A set, not a scan: calibrated blocks carry one output term per rule (6561).
    let mut seen = std::collections::HashSet::with_capacity(terms.len());
    for t in terms {
        t.validate().map_err(|e| format!("variable `{var}`: {e}"))?;
        if !seen.insert(t.name.as_str()) {
            return Err(format!("variable `{var}`: term `{}` defined twice", t.name));
        }
    }
    Ok(())
}
