//! Compiled Mamdani / Takagi–Sugeno engine: validated definition plus the rule table, and the
//! allocation-free inference loop.
//!
//! Rule activation has two paths:
//! * **table** (learned grids, and any imported engine whose rules are all
//!   complete AND rules without `not`): rules are stored per input-term cell
//!   (CSR layout). Each input contributes only its terms with non-zero
//!   membership, so a strong triangular partition visits ≤ 2ⁿ cells no matter
//!   how many rules exist;
//! * **scan** (irregular imported rule bases: don't-care inputs, `or`, `not`):
//!   every rule is evaluated from the precomputed term memberships.

use super::defuzz::{self, Piece};
use super::model::{Connective, Defuzz, EngineDef, NoRule, SNorm};
use super::terms::{LinearFn, Mf};

/// fuzzylite's `macheps`: its rules fire only when `degree ≥ 1e-6`
/// (`Rule::trigger` uses the tolerant `Op::isGt(degree, 0)`).
pub const FUZZYLITE_MACHEPS: f64 = 1e-6;

/// Largest dense rule table (cells); bigger grids use the scan path.
const MAX_TABLE_CELLS: usize = 1 << 22;

/// A definition that fails validation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid fuzzy engine: {0}")]
pub struct InvalidEngine(pub String);

impl From<InvalidEngine> for crate::Error {
    fn from(e: InvalidEngine) -> Self {
        crate::Error::Other(e.to_string())
    }
}

/// A trapezoid as `h · clamp(min((x−a)/(b−a), (d−x)/(d−c)), 0, 1)` with
/// precomputed reciprocal slopes (∞ for vertical sides: then `0·∞ = NaN` at
/// the vertex is discarded by `min`, giving the correct 1).
#[derive(Debug, Clone, Copy)]
struct Lin {
    a: f64,
    d: f64,
    ir: f64,
    ifl: f64,
    h: f64,
}

impl Lin {
    fn of(t: &super::terms::Term) -> Option<Lin> {
        let [a, b, c, d] = t.as_trapezoid()?;
        Some(Lin { a, d, ir: 1.0 / (b - a), ifl: 1.0 / (d - c), h: t.height })
    }
}

/// Centres of a strong triangular partition (`a_k = b_k−1`, `c_k = b_k+1`).
#[derive(Debug, Clone)]
struct Strong {
    centres: Vec<f64>,
    /// (n − 1) / (b_last − b_0): first guess of the interval index.
    inv_step: f64,
}

impl Strong {
    fn of(terms: &[super::terms::Term]) -> Option<Strong> {
        let tri: Vec<[f64; 3]> = terms
            .iter()
            .map(|t| match t.mf {
                super::terms::Mf::Triangle { a, b, c } if t.height == 1.0 => Some([a, b, c]),
                _ => None,
            })
            .collect::<Option<_>>()?;
        let n = tri.len();
        let strong = n >= 2
            && (1..n).all(|k| {
                tri[k][1] > tri[k - 1][1] && tri[k][0] == tri[k - 1][1] && tri[k - 1][2] == tri[k][1]
            });
        strong.then(|| Strong {
            centres: tri.iter().map(|t| t[1]).collect(),
            inv_step: (n - 1) as f64 / (tri[n - 1][1] - tri[0][1]),
        })
    }
}

/// One consequent of a rule, resolved for the hot path.
#[derive(Debug, Clone, Copy)]
struct Cons {
    out: u32,
    term: u32,
    /// Index into the flattened per-output-term degrees.
    slot: u32,
    /// Max aggregation (merge by term) rather than keeping each contribution.
    max: bool,
    /// Degrees below this do not fire: fuzzylite's 1e-6 tolerance in midpoint
    /// mode, 0 otherwise.
    fire_min: f64,
}

#[derive(Debug, Clone)]
struct Table {
    /// Cell index = Σ term_i · stride_i.
    strides: Vec<usize>,
    /// CSR: rules of cell `c` are `rules[start[c]..start[c+1]]`.
    start: Vec<u32>,
    rules: Vec<u32>,
    /// Where every cell holds at most one rule of one consequent (a learned
    /// grid): that rule per cell, in one record, so a fired cell reads one
    /// place in memory rather than five arrays (in the loop, between
    /// passages, the tables fall out of the cache).
    single: Option<Vec<CellRule>>,
}

/// The one rule of a cell: its weight and consequent; `present` is false for
/// a cell without a rule.
#[derive(Debug, Clone, Copy)]
struct CellRule {
    weight: f64,
    cons: Cons,
    present: bool,
}

/// A validated, compiled engine. Immutable; all per-call state is in `Scratch`.
#[derive(Debug, Clone)]
pub struct Engine {
    def: EngineDef,
    table: Option<Table>,
    /// Offsets of each input's / output's terms in the flattened arrays.
    in_off: Vec<usize>,
    out_off: Vec<usize>,
    /// Per input whose terms are all piecewise linear: their fast form.
    in_lin: Vec<Option<Vec<Lin>>>,
    /// Per input whose terms form a strong triangular partition: its centres.
    in_strong: Vec<Option<Strong>>,
    /// Per output term: its trapezoid (if piecewise linear).
    out_tz: Vec<Option<[f64; 4]>>,
    /// The same, prepared for the chain centroid (default for curved terms).
    out_chain_terms: Vec<defuzz::ChainTerm>,
    /// Per output term: its Takagi–Sugeno constant (0 for other shapes).
    out_const: Vec<f64>,
    /// Per output term: its first-order Takagi–Sugeno function, if linear.
    out_linear: Vec<Option<LinearFn>>,
    /// Per output: some term is linear (the weighted average reads the inputs).
    out_has_linear: Vec<bool>,
    /// Per output: its terms form a chain (`defuzz::is_chain`): the exact
    /// centroid takes the sort-free path.
    out_chain: Vec<bool>,
    /// Rule weights and flattened consequents (hot-path copies of `def.rules`).
    weights: Vec<f64>,
    cons_start: Vec<u32>,
    cons: Vec<Cons>,
    /// Rule consequents in total (bound on kept contributions, non-max aggregation).
    n_consequents: usize,
}

/// Preallocated per-caller state: evaluation never allocates once this exists
/// (`Engine::scratch`). Also holds the "previous value" of `HoldPrevious`.
#[derive(Debug, Clone)]
pub struct Scratch {
    x: Vec<f64>,
    /// Flattened input-term memberships.
    mu: Vec<f64>,
    /// Per input: its non-zero `(term, μ)` (table path), flattened with `in_off`.
    active: Vec<(u32, f64)>,
    n_active: Vec<usize>,
    /// Table walk state per level: position, partial cell index, partial degree.
    idx: Vec<usize>,
    pcell: Vec<usize>,
    pdeg: Vec<f64>,
    /// Max aggregation: per output term, the aggregated firing degree.
    alpha: Vec<f64>,
    /// Non-max aggregation: every fired `(output, term, degree)`, in rule order.
    contrib: Vec<(u32, u32, f64)>,
    /// Slots of `alpha` set by the last inference.
    touched: Vec<u32>,
    /// Per output: active term ids (max aggregation) for sampled modes.
    terms_on: Vec<u32>,
    pieces: Vec<Piece>,
    pts: Vec<f64>,
    lines: Vec<(f64, f64)>,
    prev: Vec<f64>,
    /// Output buffer of `eval1`.
    out: Vec<f64>,
    /// How many output values fell back to the no-rule policy (diagnostic).
    pub no_rule_count: u64,
    /// How many rules were evaluated, over all calls (diagnostic: the table
    /// path evaluates only the rules of activated cells).
    pub rules_visited: u64,
}

impl Engine {
    pub fn new(def: EngineDef) -> Result<Engine, InvalidEngine> {
        def.validate().map_err(InvalidEngine)?;
        Ok(Self::compile(def))
    }

    /// Compiles a definition [`EngineDef::validate`] has accepted: what
    /// [`super::read_def`] returns (the `.fis` and `.fll` readers validate
    /// what they parse, for their messages), so a loaded block is not
    /// validated twice (a quarter of compiling a learned block).
    pub(crate) fn compile(def: EngineDef) -> Engine {
        let mut in_off = vec![0];
        for v in &def.inputs {
            in_off.push(in_off.last().unwrap() + v.terms.len());
        }
        let mut out_off = vec![0];
        for v in &def.outputs {
            out_off.push(out_off.last().unwrap() + v.terms.len());
        }
        // The centroid tables only for engines with a Mamdani output: a
        // learned Takagi–Sugeno block has one term per rule, and these would
        // be most of its memory (and of its loading time, in page faults).
        let mamdani = def.outputs.iter().any(|v| !v.defuzz.is_sugeno());
        let out_tz: Vec<Option<[f64; 4]>> = if mamdani {
            def.outputs.iter().flat_map(|v| v.terms.iter().map(|t| t.as_trapezoid())).collect()
        } else {
            Vec::new()
        };
        let out_tz_lin: Vec<[f64; 4]> = out_tz.iter().map(|t| t.unwrap_or([0.0; 4])).collect();
        let out_const =
            def.outputs.iter().flat_map(|v| v.terms.iter().map(|t| t.mf.constant().unwrap_or(0.0))).collect();
        let linear_of = |t: &super::terms::Term| match t.mf {
            Mf::Linear(f) => Some(f),
            _ => None,
        };
        let out_has_linear: Vec<bool> =
            def.outputs.iter().map(|v| v.terms.iter().any(|t| linear_of(t).is_some())).collect();
        // Read only for outputs with a linear term.
        let out_linear = if out_has_linear.contains(&true) {
            def.outputs.iter().flat_map(|v| v.terms.iter().map(linear_of)).collect()
        } else {
            Vec::new()
        };
        let out_chain: Vec<bool> = (0..def.outputs.len())
            .map(|o| {
                mamdani
                    && out_tz[out_off[o]..out_off[o + 1]].iter().all(|t| t.is_some())
                    && defuzz::is_chain(&out_tz_lin[out_off[o]..out_off[o + 1]])
            })
            .collect();
        // Read only by the chain centroid.
        let out_chain_terms = if out_chain.contains(&true) {
            def.outputs
                .iter()
                .flat_map(|v| {
                    v.terms.iter().map(|t| {
                        t.as_trapezoid().map(|z| defuzz::ChainTerm::new(z, t.height)).unwrap_or_default()
                    })
                })
                .collect()
        } else {
            Vec::new()
        };
        let table = build_table(&def);
        if def.outputs.iter().any(|o| o.aggregation == SNorm::Probor) {
            // Build the Gauss–Legendre table now, not on the first inference.
            defuzz::gauss_legendre(1);
        }
        let in_strong = def.inputs.iter().map(|v| Strong::of(&v.terms)).collect();
        let in_lin =
            def.inputs.iter().map(|v| v.terms.iter().map(Lin::of).collect::<Option<Vec<Lin>>>()).collect();
        let n_consequents = def.rules.iter().map(|r| r.consequent.len()).sum();
        let weights: Vec<f64> = def.rules.iter().map(|r| r.weight).collect();
        let mut cons_start = vec![0u32];
        let mut cons = Vec::new();
        for r in &def.rules {
            for &(o, t) in &r.consequent {
                let v = &def.outputs[o];
                cons.push(Cons {
                    out: o as u32,
                    term: t as u32,
                    slot: (out_off[o] + t) as u32,
                    max: v.aggregation == SNorm::Max,
                    fire_min: if let Defuzz::Midpoint(_) = v.defuzz { FUZZYLITE_MACHEPS } else { 0.0 },
                });
            }
            cons_start.push(cons.len() as u32);
        }
        let mut table = table;
        if let Some(t) = table.as_mut() {
            t.single = single_rules(t, &weights, &cons_start, &cons);
        }
        Engine {
            def,
            table,
            in_lin,
            in_strong,
            in_off,
            out_off,
            out_tz,
            out_chain_terms,
            out_const,
            out_linear,
            out_has_linear,
            out_chain,
            weights,
            cons_start,
            cons,
            n_consequents,
        }
    }

    /// Like `new` but always scanning every rule (reference for the table
    /// path in tests, and for benchmarking it).
    pub fn new_scan(def: EngineDef) -> Result<Engine, InvalidEngine> {
        let mut e = Engine::new(def)?;
        e.table = None;
        Ok(e)
    }

    /// The reference implementation: rule scan and the general exact
    /// centroid (sorted breakpoints), none of the fast paths.
    pub fn new_reference(def: EngineDef) -> Result<Engine, InvalidEngine> {
        let mut e = Engine::new_scan(def)?;
        e.out_chain.iter_mut().for_each(|c| *c = false);
        Ok(e)
    }

    /// True when output `o`'s exact centroid takes the sort-free chain path.
    pub fn uses_chain_centroid(&self, o: usize) -> bool {
        self.out_chain[o]
    }

    pub fn def(&self) -> &EngineDef {
        &self.def
    }

    pub fn into_def(self) -> EngineDef {
        self.def
    }

    pub fn n_inputs(&self) -> usize {
        self.def.inputs.len()
    }

    pub fn n_outputs(&self) -> usize {
        self.def.outputs.len()
    }

    /// True when rule activation goes through the cell-indexed table.
    pub fn is_table_indexed(&self) -> bool {
        self.table.is_some()
    }

    /// Rebuilds with another defuzzifier on every output.
    pub fn with_defuzz(&self, d: Defuzz) -> Result<Engine, InvalidEngine> {
        let mut def = self.def.clone();
        def.set_defuzz(d);
        Engine::new(def)
    }

    /// Rebuilds with another no-rule policy on every output.
    pub fn with_no_rule(&self, policy: NoRule, default: Option<f64>) -> Result<Engine, InvalidEngine> {
        let mut def = self.def.clone();
        def.set_no_rule(policy, default);
        Engine::new(def)
    }

    /// Scratch sized for this engine (worst case), so `eval` never allocates.
    pub fn scratch(&self) -> Scratch {
        let n_in_terms = *self.in_off.last().unwrap();
        let n_out_terms = *self.out_off.last().unwrap();
        let max_out_terms = self.def.outputs.iter().map(|o| o.terms.len()).max().unwrap_or(0);
        // Max aggregation: ≤ 3 pieces per output term, crossings between them.
        // Other aggregations: ≤ 3 pieces per fired consequent, no crossings.
        let any_other = self.def.outputs.iter().any(|o| o.aggregation != SNorm::Max);
        let contrib = if any_other { self.n_consequents } else { 0 };
        // The bounds are for every output term firing at once; a grid-rule
        // engine fires a handful, so reserve at most a few thousand and let
        // the buffers grow (once) if an engine needs more.
        const RESERVE_CAP: usize = 4096;
        let max_pieces = (3 * max_out_terms.max(contrib)).min(RESERVE_CAP);
        let crossings = (3 * max_out_terms * (3 * max_out_terms).saturating_sub(1) / 2).min(RESERVE_CAP);
        Scratch {
            x: vec![0.0; self.n_inputs()],
            mu: vec![0.0; n_in_terms],
            active: vec![(0, 0.0); n_in_terms],
            n_active: vec![0; self.n_inputs()],
            idx: vec![0; self.n_inputs()],
            pcell: vec![0; self.n_inputs()],
            pdeg: vec![0.0; self.n_inputs()],
            alpha: vec![0.0; n_out_terms],
            contrib: Vec::with_capacity(contrib),
            touched: Vec::with_capacity(n_out_terms),
            terms_on: Vec::with_capacity(max_out_terms),
            pieces: Vec::with_capacity(max_pieces),
            pts: Vec::with_capacity(2 + 2 * max_pieces + crossings),
            lines: Vec::with_capacity(max_pieces),
            prev: self.def.outputs.iter().map(|o| o.default).collect(),
            out: vec![0.0; self.n_outputs()],
            no_rule_count: 0,
            rules_visited: 0,
        }
    }

    /// Evaluates one input vector (`inputs.len() == n_inputs`, in definition
    /// order) into `out` (`n_outputs`).
    pub fn eval(&self, inputs: &[f64], s: &mut Scratch, out: &mut [f64]) {
        assert_eq!(inputs.len(), self.n_inputs(), "wrong number of inputs");
        assert_eq!(out.len(), self.n_outputs(), "wrong number of outputs");
        self.fuzzify(inputs, s);
        // Only the slots the last inference set (cost independent of the term count).
        for &slot in &s.touched {
            s.alpha[slot as usize] = 0.0;
        }
        s.touched.clear();
        s.contrib.clear();
        if self.table.is_some() {
            self.activate_table(s);
        } else {
            self.activate_scan(s);
        }
        for (o, y) in out.iter_mut().enumerate() {
            *y = self.defuzzify(o, s);
        }
    }

    /// After `eval`: the aggregated firing degree of each term of `output`
    /// (max-aggregated outputs; zeros otherwise). For diagnostics and tests.
    pub fn term_degrees<'a>(&self, s: &'a Scratch, output: usize) -> &'a [f64] {
        &s.alpha[self.out_off[output]..self.out_off[output + 1]]
    }

    /// Convenience: evaluates and returns output 0 (no allocation: the
    /// output buffer lives in the scratch).
    pub fn eval1(&self, inputs: &[f64], s: &mut Scratch) -> f64 {
        let mut out = std::mem::take(&mut s.out);
        self.eval(inputs, s, &mut out);
        let y = out[0];
        s.out = out;
        y
    }

    fn fuzzify(&self, inputs: &[f64], s: &mut Scratch) {
        for (i, v) in self.def.inputs.iter().enumerate() {
            let x = if v.lock_range { inputs[i].clamp(v.min, v.max) } else { inputs[i] };
            s.x[i] = x;
            let off = self.in_off[i];
            let n = v.terms.len();
            let (mu, active) = (&mut s.mu[off..off + n], &mut s.active[off..off + n]);
            let mut k = 0;
            if x.is_nan() {
                // A NaN input belongs to no term: its rules cannot fire.
                mu.iter_mut().for_each(|m| *m = 0.0);
            } else if let (Some(sp), Some(lin), true) =
                (&self.in_strong[i], &self.in_lin[i], self.table.is_some())
            {
                // Strong triangular partition (table path: `mu` unused): only
                // the two terms around x can be non-zero; same formula as
                // below, so the degrees are bit-identical.
                let last = sp.centres.len() - 2;
                let mut j = (((x - sp.centres[0]) * sp.inv_step).max(0.0) as usize).min(last);
                while j > 0 && x < sp.centres[j] {
                    j -= 1;
                }
                while j < last && x > sp.centres[j + 1] {
                    j += 1;
                }
                for t in [j, j + 1] {
                    let l = &lin[t];
                    let m = l.h * ((x - l.a) * l.ir).min((l.d - x) * l.ifl).clamp(0.0, 1.0);
                    active[k] = (t as u32, m);
                    k += (m > 0.0) as usize;
                }
            } else if let Some(lin) = &self.in_lin[i] {
                // Branch-free: unpredictable vertex tests dominated the cost.
                // The inner `min` drops the NaN of 0·∞ at a vertical side.
                for (t, l) in lin.iter().enumerate() {
                    let m = l.h * ((x - l.a) * l.ir).min((l.d - x) * l.ifl).clamp(0.0, 1.0);
                    mu[t] = m;
                    active[k] = (t as u32, m);
                    k += (m > 0.0) as usize;
                }
            } else {
                for (t, term) in v.terms.iter().enumerate() {
                    let m = term.membership(x);
                    mu[t] = m;
                    active[k] = (t as u32, m);
                    k += (m > 0.0) as usize;
                }
            }
            s.n_active[i] = k;
        }
    }

    /// Applies rule `rule` fired with antecedent degree `antecedent`.
    #[inline(always)]
    fn fire(&self, rule: usize, antecedent: f64, s: &mut Scratch) {
        let degree = self.weights[rule] * antecedent;
        if degree.is_nan() || degree <= 0.0 {
            return;
        }
        let (a, b) = (self.cons_start[rule] as usize, self.cons_start[rule + 1] as usize);
        for c in &self.cons[a..b] {
            Self::fire_consequent(c, degree, s);
        }
    }

    /// [`Self::fire`] for a cell's single rule.
    #[inline]
    fn fire_single(c: &CellRule, antecedent: f64, s: &mut Scratch) {
        let degree = c.weight * antecedent;
        if degree.is_nan() || degree <= 0.0 {
            return;
        }
        Self::fire_consequent(&c.cons, degree, s);
    }

    #[inline]
    fn fire_consequent(c: &Cons, degree: f64, s: &mut Scratch) {
        if degree < c.fire_min {
            return;
        }
        if c.max {
            let a = &mut s.alpha[c.slot as usize];
            if *a == 0.0 {
                s.touched.push(c.slot);
            }
            *a = a.max(degree);
        } else {
            s.contrib.push((c.out, c.term, degree));
        }
    }

    fn activate_table(&self, s: &mut Scratch) {
        let table = self.table.as_ref().unwrap();
        let n = self.n_inputs();
        if s.n_active.contains(&0) {
            return;
        }
        // Iterative depth-first walk over the inputs' active terms; the
        // prefix's partial cell index and conjunction are kept per level so
        // each leaf costs one step (no recursion, no per-leaf re-reduction).
        let conj = self.def.conjunction;
        let mut level = 0;
        s.idx[0] = 0;
        loop {
            if s.idx[level] == s.n_active[level] {
                if level == 0 {
                    return;
                }
                level -= 1;
                s.idx[level] += 1;
                continue;
            }
            let (t, m) = s.active[self.in_off[level] + s.idx[level]];
            let (cell, degree) = if level == 0 {
                (t as usize * table.strides[0], m)
            } else {
                (s.pcell[level - 1] + t as usize * table.strides[level], conj.apply(s.pdeg[level - 1], m))
            };
            if level + 1 == n {
                if let Some(single) = &table.single {
                    let c = &single[cell];
                    if c.present {
                        s.rules_visited += 1;
                        Self::fire_single(c, degree, s);
                    }
                } else {
                    let (a, b) = (table.start[cell] as usize, table.start[cell + 1] as usize);
                    s.rules_visited += (b - a) as u64;
                    for &r in &table.rules[a..b] {
                        self.fire(r as usize, degree, s);
                    }
                }
                s.idx[level] += 1;
            } else {
                s.pcell[level] = cell;
                s.pdeg[level] = degree;
                level += 1;
                s.idx[level] = 0;
            }
        }
    }

    fn activate_scan(&self, s: &mut Scratch) {
        s.rules_visited += self.def.rules.len() as u64;
        for (r, rule) in self.def.rules.iter().enumerate() {
            let mut degree = match rule.connective {
                Connective::And => 1.0,
                Connective::Or => 0.0,
            };
            for (j, p) in rule.antecedent.iter().enumerate() {
                let m = s.mu[self.in_off[p.input] + p.term];
                let m = if p.negated { 1.0 - m } else { m };
                degree = if j == 0 {
                    m
                } else {
                    match rule.connective {
                        Connective::And => self.def.conjunction.apply(degree, m),
                        Connective::Or => self.def.disjunction.apply(degree, m),
                    }
                };
            }
            self.fire(r, degree, s);
        }
    }

    fn defuzzify(&self, o: usize, s: &mut Scratch) -> f64 {
        let var = &self.def.outputs[o];
        let off = self.out_off[o];
        let imp = self.def.implication;
        let (lo, hi) = (var.min, var.max);
        let max_agg = var.aggregation == SNorm::Max;
        let (area, moment) = match var.defuzz {
            Defuzz::WeightedAverage => {
                // Σw and Σw·z: "area" and "moment" of the weighted average.
                let z = &self.out_const[off..off + var.terms.len()];
                let (mut w, mut wz) = (0.0, 0.0);
                if self.out_has_linear[o] && !max_agg {
                    // First order: a linear term's value at the (range-locked) inputs.
                    let lin = &self.out_linear[off..off + var.terms.len()];
                    for &(co, t, a) in &s.contrib {
                        if co as usize == o {
                            let t = t as usize;
                            let zt = match &lin[t] {
                                Some(f) => f.value(&s.x),
                                None => z[t],
                            };
                            w += a;
                            wz += a * zt;
                        }
                    }
                } else if self.out_has_linear[o] {
                    let lin = &self.out_linear[off..off + var.terms.len()];
                    for &slot in &s.touched {
                        if let Some(k) = (slot as usize).checked_sub(off).filter(|&k| k < z.len()) {
                            let a = s.alpha[slot as usize];
                            let zk = match &lin[k] {
                                Some(f) => f.value(&s.x),
                                None => z[k],
                            };
                            w += a;
                            wz += a * zk;
                        }
                    }
                } else if max_agg {
                    for &slot in &s.touched {
                        if let Some(k) = (slot as usize).checked_sub(off).filter(|&k| k < z.len()) {
                            let a = s.alpha[slot as usize];
                            w += a;
                            wz += a * z[k];
                        }
                    }
                } else {
                    for &(co, t, a) in &s.contrib {
                        if co as usize == o {
                            w += a;
                            wz += a * z[t as usize];
                        }
                    }
                }
                (w, wz)
            }
            Defuzz::Exact if max_agg && self.out_chain[o] => {
                let n = var.terms.len();
                defuzz::chain_integrals(
                    lo,
                    hi,
                    &self.out_chain_terms[off..off + n],
                    &s.alpha[off..off + n],
                    imp,
                )
            }
            Defuzz::Exact if var.aggregation == SNorm::Sum => {
                let terms = &var.terms;
                let tz = &self.out_tz;
                defuzz::sum_integrals(
                    lo,
                    hi,
                    s.contrib.iter().filter(|c| c.0 as usize == o).map(|&(_, t, a)| {
                        let t = t as usize;
                        (tz[off + t].expect("validated: exact needs linear terms"), terms[t].height, a)
                    }),
                    imp,
                )
            }
            Defuzz::Exact => {
                s.pieces.clear();
                if max_agg {
                    for (k, &a) in s.alpha[off..off + var.terms.len()].iter().enumerate() {
                        if a > 0.0 {
                            let tz = self.out_tz[off + k].expect("validated: exact needs linear terms");
                            defuzz::push_pieces(&mut s.pieces, tz, var.terms[k].height, a, imp, k as u32);
                        }
                    }
                } else {
                    for (g, &(co, t, a)) in s.contrib.iter().enumerate() {
                        if co as usize == o {
                            let t = t as usize;
                            let tz = self.out_tz[off + t].expect("validated: exact needs linear terms");
                            defuzz::push_pieces(&mut s.pieces, tz, var.terms[t].height, a, imp, g as u32);
                        }
                    }
                }
                defuzz::exact_integrals(lo, hi, var.aggregation, &s.pieces, &mut s.pts, &mut s.lines)
            }
            Defuzz::Midpoint(n) | Defuzz::Discrete(n) => {
                let midpoint = matches!(var.defuzz, Defuzz::Midpoint(_));
                let sums = |mu: &dyn Fn(f64) -> f64| {
                    if midpoint {
                        defuzz::midpoint_sums(lo, hi, n, mu)
                    } else {
                        defuzz::discrete_sums(lo, hi, n, mu)
                    }
                };
                if max_agg {
                    s.terms_on.clear();
                    let alpha = &s.alpha[off..off + var.terms.len()];
                    s.terms_on.extend((0..var.terms.len() as u32).filter(|&k| alpha[k as usize] > 0.0));
                    let (terms_on, terms) = (&s.terms_on, &var.terms);
                    if terms_on.is_empty() {
                        (0.0, 0.0)
                    } else {
                        sums(&|x| {
                            let mut mu = 0.0f64;
                            for &k in terms_on {
                                mu = mu.max(imp.apply(terms[k as usize].membership(x), alpha[k as usize]));
                            }
                            mu
                        })
                    }
                } else {
                    let (contrib, terms, agg) = (&s.contrib, &var.terms, var.aggregation);
                    if !contrib.iter().any(|c| c.0 as usize == o) {
                        (0.0, 0.0)
                    } else {
                        sums(&|x| {
                            let mut mu = 0.0f64;
                            for &(co, t, a) in contrib {
                                if co as usize == o {
                                    mu = agg.apply(mu, imp.apply(terms[t as usize].membership(x), a));
                                }
                            }
                            mu
                        })
                    }
                }
            }
        };
        let value = if area > 0.0 && area.is_finite() {
            let v = moment / area;
            if var.lock_range { v.clamp(lo, hi) } else { v }
        } else {
            s.no_rule_count += 1;
            match var.no_rule {
                NoRule::Default => var.default,
                NoRule::HoldPrevious => s.prev[o],
                NoRule::MidRange => 0.5 * (lo + hi),
            }
        };
        if !value.is_nan() {
            s.prev[o] = value;
        }
        value
    }
}

/// The table path applies when every rule is a complete AND rule naming each
/// input exactly once without `not` (then its degree is the conjunction of the
/// cell's memberships, whatever the term shapes).
fn build_table(def: &EngineDef) -> Option<Table> {
    let n = def.inputs.len();
    let mut cells = 1usize;
    let mut strides = vec![0; n];
    for (i, v) in def.inputs.iter().enumerate().rev() {
        strides[i] = cells;
        cells = cells.checked_mul(v.terms.len())?;
    }
    if cells > MAX_TABLE_CELLS || def.rules.len() >= u32::MAX as usize {
        return None;
    }
    let mut cell_of = Vec::with_capacity(def.rules.len());
    let mut seen = vec![false; n];
    for r in &def.rules {
        if r.antecedent.len() != n || (n > 1 && r.connective != Connective::And) {
            return None;
        }
        seen.fill(false);
        let mut cell = 0;
        for p in &r.antecedent {
            if p.negated || seen[p.input] {
                return None;
            }
            seen[p.input] = true;
            cell += p.term * strides[p.input];
        }
        cell_of.push(cell);
    }
    // Counting sort keeps rules in definition order inside each cell.
    let mut start = vec![0u32; cells + 1];
    for &c in &cell_of {
        start[c + 1] += 1;
    }
    for c in 0..cells {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut rules = vec![0u32; def.rules.len()];
    for (r, &c) in cell_of.iter().enumerate() {
        rules[fill[c] as usize] = r as u32;
        fill[c] += 1;
    }
    Some(Table { strides, start, rules, single: None })
}

/// The consequent field of a [`CellRule`] without a rule (never read).
const NO_CONSEQUENT: Cons = Cons { out: 0, term: 0, slot: 0, max: true, fire_min: 0.0 };

/// [`Table::single`] of `table`, when every cell holds at most one rule and
/// that rule one consequent.
fn single_rules(table: &Table, weights: &[f64], cons_start: &[u32], cons: &[Cons]) -> Option<Vec<CellRule>> {
    let cells = table.start.len() - 1;
    let mut out = Vec::with_capacity(cells);
    for c in 0..cells {
        let rules = &table.rules[table.start[c] as usize..table.start[c + 1] as usize];
        match rules {
            [] => out.push(CellRule { weight: 0.0, cons: NO_CONSEQUENT, present: false }),
            &[r] => {
                let r = r as usize;
                let (a, b) = (cons_start[r] as usize, cons_start[r + 1] as usize);
                if b != a + 1 {
                    return None;
                }
                out.push(CellRule { weight: weights[r], cons: cons[a], present: true });
            }
            _ => return None,
        }
    }
    Some(out)
}

/// Mean wall-clock nanoseconds per inference of `engine` over `rows` (each
/// `n_inputs` long), best of `repeats` passes (≥ 1). For `itire bench`.
pub fn bench_block(engine: &Engine, rows: &[Vec<f64>], repeats: usize) -> f64 {
    let mut s = engine.scratch();
    let mut out = vec![0.0; engine.n_outputs()];
    let mut best = f64::INFINITY;
    let mut sink = 0.0;
    for _ in 0..repeats.max(1) {
        let t0 = std::time::Instant::now();
        for r in rows {
            engine.eval(r, &mut s, &mut out);
            sink += out[0];
        }
        let ns = t0.elapsed().as_nanos() as f64 / rows.len().max(1) as f64;
        best = best.min(ns);
    }
    std::hint::black_box(sink);
    best
}

/// Deterministic pseudo-random rows uniform in each input's range (for
/// benchmarks and tests; splitmix64 so it needs no RNG state elsewhere).
pub fn random_rows(engine: &Engine, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut state = seed;
    let mut next = move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n).map(|_| engine.def().inputs.iter().map(|v| v.min + (v.max - v.min) * next()).collect()).collect()
}
