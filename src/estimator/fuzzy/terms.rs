//! Membership functions (linguistic terms).
//!
//! Triangles and trapezoids are the native, piecewise-linear shapes (the exact
//! centroid needs them on outputs). Gaussian and generalised-bell shapes exist
//! so that imported MATLAB / fuzzylite engines can be evaluated. A constant is
//! a zero-order Takagi–Sugeno consequent (MATLAB `constant`, fuzzylite
//! `Constant`): it has no membership function, only the value a fired rule
//! contributes to the weighted average. A linear term is a first-order one
//! (MATLAB `linear`, fuzzylite `Linear`): the value is `Σ aᵢ·xᵢ + c` of the
//! engine's inputs `xᵢ`.

/// The shape of a membership function, with fuzzylite's parameter order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mf {
    /// Vertices `a ≤ b ≤ c`, peak at `b`.
    Triangle { a: f64, b: f64, c: f64 },
    /// Vertices `a ≤ b ≤ c ≤ d`, plateau on `[b, c]`.
    Trapezoid { a: f64, b: f64, c: f64, d: f64 },
    /// `exp(-(x-mean)²/(2 sd²))`.
    Gaussian { mean: f64, sd: f64 },
    /// `1 / (1 + |(x-center)/width|^(2 slope))` (MATLAB `gbellmf [width slope center]`).
    Bell { center: f64, width: f64, slope: f64 },
    /// A Takagi–Sugeno output value (outputs with `Defuzz::WeightedAverage` only).
    Constant { value: f64 },
    /// A first-order Takagi–Sugeno output: `a₁x₁ + … + aₙxₙ + c` of the
    /// engine's n inputs (outputs with `Defuzz::WeightedAverage` only).
    Linear(LinearFn),
}

/// Most inputs a [`Mf::Linear`] term can take (the coefficients are stored
/// inline so that terms stay `Copy`).
pub const LINEAR_MAX_INPUTS: usize = 8;

/// The coefficients `[a₁ … aₙ c]` of a linear term, in MATLAB's and
/// fuzzylite's order (input coefficients, then the constant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearFn {
    coefs: [f64; LINEAR_MAX_INPUTS + 1],
    len: u8,
}

impl LinearFn {
    /// `[a₁ … aₙ c]`; None for more than `LINEAR_MAX_INPUTS` inputs or none.
    pub fn new(coefficients: &[f64]) -> Option<LinearFn> {
        if coefficients.is_empty() || coefficients.len() > LINEAR_MAX_INPUTS + 1 {
            return None;
        }
        let mut coefs = [0.0; LINEAR_MAX_INPUTS + 1];
        coefs[..coefficients.len()].copy_from_slice(coefficients);
        Some(LinearFn { coefs, len: coefficients.len() as u8 })
    }

    /// `[a₁ … aₙ c]`.
    #[inline]
    pub fn coefficients(&self) -> &[f64] {
        &self.coefs[..self.len as usize]
    }

    /// The number of inputs it reads (`n`).
    #[inline]
    pub fn n_inputs(&self) -> usize {
        self.len as usize - 1
    }

    /// `Σ aᵢ·xᵢ + c` (`x.len() == n_inputs`).
    #[inline]
    pub fn value(&self, x: &[f64]) -> f64 {
        let n = self.n_inputs();
        x.iter().zip(&self.coefs[..n]).fold(self.coefs[n], |acc, (xi, ai)| acc + ai * xi)
    }
}

/// A named term: a shape scaled by `height` (1 unless the file says otherwise).
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    pub name: String,
    pub mf: Mf,
    pub height: f64,
}

impl Term {
    pub fn new(name: impl Into<String>, mf: Mf) -> Self {
        Term { name: name.into(), mf, height: 1.0 }
    }

    pub fn triangle(name: impl Into<String>, a: f64, b: f64, c: f64) -> Self {
        Term::new(name, Mf::Triangle { a, b, c })
    }

    pub fn constant(name: impl Into<String>, value: f64) -> Self {
        Term::new(name, Mf::Constant { value })
    }

    /// A first-order Takagi–Sugeno term `[a₁ … aₙ c]` (None: see [`LinearFn::new`]).
    pub fn linear(name: impl Into<String>, coefficients: &[f64]) -> Option<Self> {
        LinearFn::new(coefficients).map(|f| Term::new(name, Mf::Linear(f)))
    }

    pub fn trapezoid(name: impl Into<String>, a: f64, b: f64, c: f64, d: f64) -> Self {
        Term::new(name, Mf::Trapezoid { a, b, c, d })
    }

    /// Membership degree at `x`. A NaN input belongs to no term (degree 0),
    /// so it can never fire a rule.
    #[inline]
    pub fn membership(&self, x: f64) -> f64 {
        if x.is_nan() {
            return 0.0;
        }
        self.height * self.mf.membership(x)
    }

    /// The term as a trapezoid `(a, b, c, d)` if it is piecewise linear.
    #[inline]
    pub fn as_trapezoid(&self) -> Option<[f64; 4]> {
        self.mf.as_trapezoid()
    }

    /// Checks the parameters; the message says what was found and expected.
    pub fn validate(&self) -> Result<(), String> {
        let finite = |v: &[f64]| v.iter().all(|p| p.is_finite());
        let bad = match self.mf {
            Mf::Triangle { a, b, c } if !(finite(&[a, b, c]) && a <= b && b <= c && a < c) => Some(format!(
                "triangle a={a} b={b} c={c}: expected three finite numbers with a ≤ b ≤ c and a < c"
            )),
            Mf::Trapezoid { a, b, c, d }
                if !(finite(&[a, b, c, d]) && a <= b && b <= c && c <= d && a < d) =>
            {
                Some(format!(
                    "trapezoid a={a} b={b} c={c} d={d}: expected four finite numbers with a ≤ b ≤ c ≤ d \
                     and a < d"
                ))
            }
            Mf::Gaussian { mean, sd } if !(finite(&[mean, sd]) && sd > 0.0) => {
                Some(format!("gaussian mean={mean} sd={sd}: expected finite numbers with sd > 0"))
            }
            Mf::Bell { center, width, slope } if !(finite(&[center, width, slope]) && width != 0.0) => {
                Some(format!(
                    "bell center={center} width={width} slope={slope}: expected finite numbers with width ≠ 0"
                ))
            }
            Mf::Constant { value } if !value.is_finite() => {
                Some(format!("constant {value}: expected a finite number"))
            }
            Mf::Linear(f) if !finite(f.coefficients()) => {
                Some(format!("linear {:?}: expected finite coefficients", f.coefficients()))
            }
            _ => None,
        };
        if let Some(bad) = bad {
            return Err(format!("term `{}`: {bad}", self.name));
        }
        if !(self.height.is_finite() && self.height > 0.0 && self.height <= 1.0) {
            return Err(format!("term `{}`: height {} must be in (0, 1]", self.name, self.height));
        }
        Ok(())
    }
}

impl Mf {
    /// Unit-height membership (exact arithmetic, no tolerance at the vertices).
    #[inline]
    pub fn membership(&self, x: f64) -> f64 {
        match *self {
            Mf::Triangle { a, b, c } => {
                if x < a || x > c {
                    0.0
                } else if x == b {
                    1.0
                } else if x < b {
                    (x - a) / (b - a)
                } else {
                    (c - x) / (c - b)
                }
            }
            Mf::Trapezoid { a, b, c, d } => {
                if x < a || x > d {
                    0.0
                } else if x < b {
                    ((x - a) / (b - a)).min(1.0)
                } else if x <= c {
                    1.0
                } else if x < d {
                    (d - x) / (d - c)
                } else {
                    0.0
                }
            }
            Mf::Gaussian { mean, sd } => (-(x - mean) * (x - mean) / (2.0 * sd * sd)).exp(),
            Mf::Bell { center, width, slope } => 1.0 / (1.0 + ((x - center) / width).abs().powf(2.0 * slope)),
            // No membership function: validation keeps constants off inputs
            // and off Mamdani outputs, so this is never evaluated.
            Mf::Constant { .. } | Mf::Linear(_) => 0.0,
        }
    }

    #[inline]
    pub fn as_trapezoid(&self) -> Option<[f64; 4]> {
        match *self {
            Mf::Triangle { a, b, c } => Some([a, b, b, c]),
            Mf::Trapezoid { a, b, c, d } => Some([a, b, c, d]),
            _ => None,
        }
    }

    /// The value of a Takagi–Sugeno constant.
    #[inline]
    pub fn constant(&self) -> Option<f64> {
        match *self {
            Mf::Constant { value } => Some(value),
            _ => None,
        }
    }

    /// True for Takagi–Sugeno output terms (constant or linear).
    #[inline]
    pub fn is_sugeno(&self) -> bool {
        matches!(self, Mf::Constant { .. } | Mf::Linear(_))
    }

    /// True for shapes the exact centroid can integrate in closed form.
    pub fn is_piecewise_linear(&self) -> bool {
        self.as_trapezoid().is_some()
    }
}

/// `n` uniform triangles forming a strong partition of `[lo, hi]` (memberships
/// sum to 1 everywhere in the range). The end triangles extend one spacing past
/// the range so the end terms are 1 at the range ends, as in the seed's
/// normalised [-1, 1] variables. `n ≥ 2`.
pub fn uniform_partition(prefix: &str, n: usize, lo: f64, hi: f64) -> Vec<Term> {
    assert!(n >= 2, "a partition needs at least two terms");
    let step = (hi - lo) / (n - 1) as f64;
    // Centres computed from the ends (not by accumulation) so both ends are exact.
    let centre = |j: isize| {
        if j == (n - 1) as isize { hi } else { lo + j as f64 * step }
    };
    (0..n as isize)
        .map(|j| {
            let b = centre(j);
            let a = if j == 0 { lo - step } else { centre(j - 1) };
            let c = if j == (n - 1) as isize { hi + step } else { centre(j + 1) };
            Term::triangle(format!("{prefix}{j}"), a, b, c)
        })
        .collect()
}

/// Triangles forming a strong partition with peaks at `peaks` (strictly
/// increasing, at least two): memberships sum to 1 between the first and last
/// peak; the end triangles reach as far past their peak as the neighbouring
/// peak lies inside, as in [`uniform_partition`].
pub fn strong_partition(prefix: &str, peaks: &[f64]) -> Vec<Term> {
    let n = peaks.len();
    assert!(n >= 2 && peaks.windows(2).all(|w| w[0] < w[1]), "a partition needs increasing peaks");
    (0..n)
        .map(|j| {
            let b = peaks[j];
            let a = if j == 0 { b - (peaks[1] - b) } else { peaks[j - 1] };
            let c = if j == n - 1 { b + (b - peaks[n - 2]) } else { peaks[j + 1] };
            Term::triangle(format!("{prefix}{j}"), a, b, c)
        })
        .collect()
}
