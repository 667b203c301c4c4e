//! `itire rig` and `itire calibrate`: run the virtual rig (or read its CSV),
//! learn the cascade (seed or `itire` blocks) by Wang–Mendel and a least-
//! squares consequent fit, score it on held-out and off-grid rig conditions,
//! check each car tire's gauges on the rig (span check), fit the Pacejka
//! baseline, and write one `.fis` per block plus a manifest.
//!
//! Only calibration data reaches the estimator: the rig's conditions and
//! features. Nothing from the runs that are later scored.

use crate::error::{Error, InputError, Result, write_atomic};
use crate::estimator::align::FeatureWalk;
use crate::estimator::baseline::{FitOptions, PacejkaFit};
use crate::estimator::cascade::{
    Architecture, BlockDef, BlockManifest, Cascade, DriftBlocks, MANIFEST, MANIFEST_FORMAT, Manifest,
    OutputCorrection, RESIDUAL_KNOTS, RESIDUAL_SPEEDS, Range, ResidualTable, Source, UnitCorrection,
    block_stem, is_reported, offset_of, prepare,
};
use crate::estimator::fuzzy::EngineDef;
use crate::estimator::learn::{ConflictPolicy, CoveragePolicy, LearnSettings, wang_mendel_columns};
use crate::fit;
use crate::metrics::ErrorAccumulator;
use crate::rig::{self, Doe, RigCondition, RigRow, RigSettings};
use crate::scenario::{AXLE_DIRS, default_vehicle_path};
use crate::sensor::SensorConfig;
use crate::trends::{FeatureTrends, TRENDS_FILE};
use crate::types::{Feature, Quantity, Wheel};
use crate::vehicle::VehicleModel;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct RigArgs {
    /// Output folder for rig.csv, fits.md (and plots).
    #[arg(long, default_value = "out/rig")]
    pub out: PathBuf,
    /// Design of experiment: `seed` (the paper's) or `vehicle` (the car's envelope).
    #[arg(long, default_value = "vehicle")]
    pub preset: String,
    /// Vehicle file whose front tire and sensor go on the rig.
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// Seed of the rig's random streams (sensor noise, drift); the same seed gives the same rig.csv.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Sensor unit on the rig: `rig` (the calibration tire) or a car wheel (L1, R1, L2, R2).
    #[arg(long, default_value = "rig")]
    pub unit: String,
    /// Which of the car's tires goes on the rig: `front` or `rear`.
    #[arg(long, default_value = "front")]
    pub axle: String,
    /// Write PNG plots of the main trends.
    #[arg(long)]
    pub plots: bool,
}

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("destination").required(true).args(["out", "in_place"])))]
pub struct CalibrateArgs {
    /// Learn from recorded rig data instead of running the rig: a folder with
    /// `front/rig.csv` and `rear/rig.csv` (what `itire rig --axle front --out
    /// DIR/front` and `--axle rear --out DIR/rear` write) or `front.csv` and
    /// `rear.csv`; or one CSV for both axles' tires.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Sensor preset of the DAQ to calibrate for (default: the vehicle's);
    /// another preset's estimator goes to `<estimator dir>-<preset>`.
    #[arg(long)]
    pub sensor: Option<String>,
    /// Output folder for the new estimator (`DIR/front`, `DIR/rear`). Give this
    /// or `--in-place`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite the vehicle's own estimator folder (for the built-in car the
    /// committed `vehicles/f3/estimator/`, which every run and test loads).
    #[arg(long = "in-place")]
    pub in_place: bool,
    /// Vehicle file whose tires and sensor are calibrated (default: the built-in F3-like car).
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// Seed of the rig runs' random streams and of the learning; the same seed gives the same blocks.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Block structure to learn (default: the vehicle file's `[estimator] cascade`, else `seed`).
    #[arg(long, value_enum)]
    pub cascade: Option<Architecture>,
    /// Only fit the rig's feature trends (what `--protocol seed` reads) and
    /// write `trends.json` into each axle's estimator folder, leaving the
    /// estimator's own files as they are.
    #[arg(long)]
    pub trends_only: bool,
}

/// The rig CSV of the `axle` tire under `--rig path` (see [`CalibrateArgs::rig`]).
fn rig_csv_of(path: &Path, axle: &str) -> Result<PathBuf, InputError> {
    if !path.is_dir() {
        if axle == AXLE_DIRS[0] && path.is_file() {
            eprintln!("warning: {} is the rig data of both axles' tires", path.display());
        }
        return Ok(path.to_path_buf());
    }
    let candidates = [path.join(axle).join("rig.csv"), path.join(format!("{axle}.csv"))];
    candidates.iter().find(|p| p.is_file()).cloned().ok_or_else(|| {
        InputError::new(
            path,
            format!(
                "no rig data for the {axle} tire: expected {} (`itire rig --axle {axle} --out {}`) or {}",
                candidates[0].display(),
                path.join(axle).display(),
                candidates[1].display()
            ),
        )
    })
}

fn sensor_of(vehicle_path: &Path, model: &VehicleModel) -> Result<SensorConfig> {
    Ok(crate::scenario::sensor_config(vehicle_path, &model.config.sensor, None)?)
}

fn progress(len: u64, what: &str) -> indicatif::ProgressBar {
    let pb = indicatif::ProgressBar::new(len);
    pb.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{{spinner}} {what} {{bar:30}} {{pos}}/{{len}} [{{elapsed}}]"
        ))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    pb
}

/// The rig DOE `name`; `vehicle` is the car's envelope at `pressure_bar`
/// (the pressure of the axle whose tire goes on the rig).
pub fn doe_by_name(name: &str, pressure_bar: f64) -> Result<Doe> {
    match name {
        "seed" => Ok(Doe::seed()),
        "vehicle" => Ok(Doe::vehicle(pressure_bar)),
        other => Err(Error::usage(format!("--preset `{other}`: expected `seed` or `vehicle`"))),
    }
}

pub fn run_rig(a: &RigArgs) -> Result<()> {
    let vehicle = a.vehicle.clone().unwrap_or_else(default_vehicle_path);
    let model = VehicleModel::load(&vehicle)?;
    let sensor = sensor_of(&vehicle, &model)?;
    if a.unit != "rig" && Wheel::from_name(&a.unit).is_none() {
        return Err(Error::usage(format!("--unit `{}`: expected rig, L1, R1, L2 or R2", a.unit)));
    }
    let wheel = match a.axle.as_str() {
        "front" => Wheel::L1,
        "rear" => Wheel::L2,
        other => return Err(Error::usage(format!("--axle `{other}`: expected `front` or `rear`"))),
    };
    let tire = model.tire_params(wheel);
    let doe = doe_by_name(&a.preset, model.pressure(wheel) / 1e5)?;
    let settings = RigSettings { seed: a.seed, unit: a.unit.clone(), ..Default::default() };
    // Refuse an unusable output folder before the rig runs, not after.
    crate::error::create_dir_all(&a.out)?;
    let pb = progress(doe.conditions().len() as u64, "rig");
    let rows = rig::run_doe(tire, &sensor, &doe, &settings, Some(&pb));
    pb.finish_and_clear();
    rig::write_csv(&a.out.join("rig.csv"), &rows)?;
    let fits = fit_report(&rows);
    write_atomic(&a.out.join("fits.md"), fits.as_bytes())?;
    crate::outln!("{fits}")?;
    if a.plots {
        crate::plots::rig_figures(&a.out, &rows)?;
    }
    eprintln!("{} conditions → {}", rows.len(), a.out.join("rig.csv").display());
    Ok(())
}

/// R² of first- and second-order curves and surfaces of each feature against
/// the working conditions (the seed's Figures 6–7 and matrix \[A]).
pub fn fit_report(rows: &[RigRow]) -> String {
    let col = |f: &dyn Fn(&RigRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let fz = col(&|r| r.condition.fz);
    let alpha = col(&|r| r.condition.alpha_deg);
    let speed = col(&|r| r.condition.speed_kmh);
    let fy = col(&|r| r.fy);
    let fx = col(&|r| r.fx);
    let vars: [(&str, &Vec<f64>); 5] = [("Fz", &fz), ("α", &alpha), ("V", &speed), ("Fy", &fy), ("Fx", &fx)];
    let pairs: [(usize, usize); 4] = [(0, 1), (1, 2), (0, 3), (0, 4)];
    let mut s = String::from("## Rig fits: R² of each feature against the working conditions\n\n");
    let _ = write!(s, "| feature |");
    for (n, _) in &vars {
        let _ = write!(s, " {n} (1st/2nd) |");
    }
    for (i, j) in pairs {
        let _ = write!(s, " {},{} surface (1st/2nd) |", vars[i].0, vars[j].0);
    }
    s.push('\n');
    s.push_str(&"|---".repeat(1 + vars.len() + pairs.len()));
    s.push_str("|\n");
    for f in Feature::ALL {
        let y = col(&|r| r.features[f.index()]);
        let _ = write!(s, "| {} |", f.name());
        let r2 = |x1: &Vec<f64>, x2: Option<&Vec<f64>>, o: usize| {
            fit::fit(&["x", "y"], x1, x2.map(|v| v.as_slice()), &y, o).map(|p| p.r2).unwrap_or(f64::NAN)
        };
        for (_, x) in &vars {
            let _ = write!(s, " {:.3}/{:.3} |", r2(x, None, 1), r2(x, None, 2));
        }
        for (i, j) in pairs {
            let _ = write!(
                s,
                " {:.3}/{:.3} |",
                r2(vars[i].1, Some(vars[j].1), 1),
                r2(vars[i].1, Some(vars[j].1), 2)
            );
        }
        s.push('\n');
    }
    s
}

/// How one block is learned.
#[derive(Debug, Clone)]
pub struct BlockPlan {
    pub def: BlockDef,
    pub input_terms: Vec<usize>,
    /// Output terms of the Wang–Mendel partition (also the width of the tuned
    /// consequent triangles: half-width 2/(n − 1)).
    pub output_terms: usize,
    /// Take the tensile peaks above their gauge's offset (εy2f − OSy2, …),
    /// which cancels the drift they share with it.
    pub peaks_above_offset: bool,
    /// Learn from the free-rolling (κ = 0) conditions only, as the seed's
    /// rig, which had no traction or braking.
    pub free_rolling_only: bool,
    /// Learn only from the conditions below the force peak (see
    /// [`CascadeSettings::max_utilisation`]).
    pub below_peak_only: bool,
}

/// The blocks to learn and the learning options.
#[derive(Debug, Clone)]
pub struct CascadeSettings {
    pub blocks: Vec<BlockPlan>,
    /// Every n-th rig condition is held out of learning and scored.
    pub hold_out_every: usize,
    /// Fit the consequents by least squares after Wang–Mendel (product
    /// operators, one narrow consequent per rule); false = plain Wang–Mendel
    /// (min/max, consequents on the uniform output partition).
    pub fit_consequents: bool,
    /// "Below the force peak": |Fy| at most this share of the largest |Fy| at
    /// the same load, speed and κ (the seed-structure α block learns only
    /// there; every report also scores these conditions apart).
    pub max_utilisation: f64,
    /// Weight of the second-difference penalty of the consequent fit; 0: fit
    /// only the rules the data fire (the others keep Wang–Mendel's).
    pub smoothness: f64,
}

impl CascadeSettings {
    pub fn new(architecture: Architecture) -> Self {
        // Three-input blocks get finer partitions than the four-input ones.
        let uniform = |def: &BlockDef| if def.inputs.len() == 3 { vec![15; 3] } else { vec![9; 4] };
        let plan =
            |def: BlockDef, input_terms, peaks_above_offset, free_rolling_only, below_peak_only| BlockPlan {
                def,
                input_terms,
                output_terms: 81,
                peaks_above_offset,
                free_rolling_only,
                below_peak_only,
            };
        let blocks = architecture.blocks().into_iter();
        let blocks = match architecture {
            // Blocks fed by peaks only (Fz, Fx) take them above their offsets;
            // the blocks that ignore Fx learn from free rolling.
            Architecture::Seed => blocks
                .map(|d| {
                    let peaks_only =
                        d.inputs.iter().all(|s| !matches!(s, Source::Feature(f) if offset_of(*f).is_none()));
                    let free = d.output != Quantity::Fx;
                    let below_peak = d.output == Quantity::Alpha;
                    let terms = uniform(&d);
                    plan(d, terms, peaks_only, free, below_peak)
                })
                .collect(),
            // Every block's inputs are chosen to be insensitive to what it
            // does not estimate, so every block learns from all conditions.
            // α too: the rig stops at ±5°, short of the peak (≈ 8°), where Fy
            // still grows by 6–8 % from 3.5° to 5°, enough to read α from.
            // The α block's grid is finest along F̂y/F̂z, where α bends most
            // (near each load's peak); OSx only corrects it (3 terms).
            // Fx, read from the peaks' front/rear asymmetry, gets a finer grid
            // where the peaks are resolved (FX_TERMS_RESOLVED_PEAKS).
            Architecture::Itire | Architecture::ItireOffsets => blocks
                .map(|d| {
                    let terms = if d.output == Quantity::Alpha {
                        [35, 25, 3][..d.inputs.len()].to_vec()
                    } else if d.output == Quantity::Fx && architecture == Architecture::Itire {
                        vec![FX_TERMS_RESOLVED_PEAKS; d.inputs.len()]
                    } else {
                        uniform(&d)
                    };
                    plan(d, terms, true, false, false)
                })
                .collect(),
        };
        let smoothness = match architecture {
            Architecture::Seed => 0.0,
            Architecture::Itire | Architecture::ItireOffsets => SMOOTHNESS,
        };
        Self { blocks, hold_out_every: 7, fit_consequents: true, max_utilisation: 0.9, smoothness }
    }
}

impl Default for CascadeSettings {
    fn default() -> Self {
        Self::new(Architecture::Seed)
    }
}

/// Terms per input of the `itire` Fx block (εy1f, εy1r, εy2f, εy2r). Over the
/// DOE's slip ratios Fx moves the front and rear peaks apart by about
/// ±130 µε, a quarter of the 9-term spacing (536 µε): one cell's corners
/// carry Fx's whole swing and its change with the load. On the rig, Fx held
/// out / off the grid, front and rear tire: 9 terms 0.026 / 0.024 and 0.025 /
/// 0.023; 11: 0.022 / 0.020 and 0.022 / 0.020; 13: 0.020 / 0.020 and 0.0195 /
/// 0.0205; 15: 0.019 / 0.022 and 0.018 / 0.023 (between the levels it fits
/// noise). At 1 kHz (`itire-offsets`) a few samples resolve the asymmetry and
/// 13 terms were worse (off the grid 0.2136 → 0.2150): 9 there.
const FX_TERMS_RESOLVED_PEAKS: usize = 13;

/// The seed's rule count per block output (its Figure 9), for comparison.
fn seed_rules(q: Quantity) -> usize {
    match q {
        Quantity::Alpha => 21,
        Quantity::Fz => 217,
        Quantity::Fy => 460,
        Quantity::Fx => 145,
    }
}

/// Normalized output range of a fitted block: ±1 is the calibration range.
/// Wide, because a consequent sits at a cell corner: where the data end
/// inside a cell (α = ±5° at low load), the corner beyond them must overshoot
/// ±1 for the interpolation to reach the data; a clamp at ±1.2 cost the α
/// block 0.114 → 0.047 and the Fx block 0.064 → 0.026 in held-out E.
const OUTPUT_SPAN: f64 = 2.0;
/// Ridge weight pulling the fitted consequents toward Wang–Mendel's.
const RIDGE: f64 = 1e-3;
/// Second-difference weight of the smooth consequent fit (`itire` blocks).
const SMOOTHNESS: f64 = 1e-2;
/// Its ridge toward the Wang–Mendel centres: only enough to make the system
/// definite (the penalty leaves multilinear functions free).
const SMOOTH_RIDGE: f64 = 1e-6;

fn truth_of(row: &RigRow, q: Quantity) -> f64 {
    match q {
        Quantity::Alpha => row.condition.alpha_deg.to_radians(),
        Quantity::Fz => row.condition.fz,
        Quantity::Fx => row.fx,
        Quantity::Fy => row.fy,
    }
}

pub struct Learned {
    pub manifest: Manifest,
    pub defs: Vec<EngineDef>,
    pub report: String,
    /// Normalized errors of the whole cascade on the held-out conditions (α, Fz, Fx, Fy).
    pub held_out: [ErrorAccumulator; 4],
    /// The same on the held-out free-rolling (κ = 0) conditions.
    pub held_out_free_rolling: [ErrorAccumulator; 4],
}

/// Row-major strides of a grid with `terms` terms per axis, and its cell count.
fn grid_strides(terms: &[usize]) -> (Vec<usize>, usize) {
    let mut strides = vec![0; terms.len()];
    let mut stride = 1;
    for i in (0..terms.len()).rev() {
        strides[i] = stride;
        stride *= terms[i];
    }
    (strides, stride)
}

/// The firing strengths of the grid cells a normalized input activates in
/// uniform strong partitions, with product conjunction: (cell, strength).
/// The strengths are the multilinear weights of the cell corners; they sum to 1.
fn active_cells(x: &[f64], terms: &[usize]) -> Vec<(usize, f64)> {
    let (strides, _) = grid_strides(terms);
    let mut cells: Vec<(usize, f64)> = vec![(0, 1.0)];
    for (i, &n) in terms.iter().enumerate() {
        let step = 2.0 / (n - 1) as f64;
        let u = ((x[i].clamp(-1.0, 1.0) + 1.0) / step).min((n - 1) as f64);
        let lo = (u.floor() as usize).min(n - 2);
        let f = u - lo as f64;
        let mut next = Vec::with_capacity(cells.len() * 2);
        for &(c, m) in &cells {
            if f < 1.0 {
                next.push((c + lo * strides[i], m * (1.0 - f)));
            }
            if f > 0.0 {
                next.push((c + (lo + 1) * strides[i], m * f));
            }
        }
        cells = next;
    }
    cells
}

/// Fits the consequents of a Wang–Mendel rule base by least squares.
///
/// The fitted block is a zero-order Takagi–Sugeno system: product
/// conjunction, one constant consequent cₖ per rule, weighted average. On
/// uniform strong input partitions the firing degrees of the grid cells are
/// the multilinear weights wₖ of the cell corners (Σ wₖ = 1), so the block
/// computes Σ wₖ·cₖ, the multilinear interpolation of its consequents. That
/// is linear in the cₖ, so they are solved for exactly: ridge least squares
/// on the calibration data, pulled toward the Wang–Mendel centres where the
/// data say little. (It is what a product/sum Mamdani block with one narrow
/// triangle per rule computes with the exact centroid, but MATLAB and
/// fuzzylite evaluate it exactly at their defaults.)
fn fit_consequents(
    def: &EngineDef,
    terms: &[usize],
    cols: &[Vec<f64>],
    ys: &[f64],
    ridge: f64,
    smoothness: f64,
) -> Result<EngineDef> {
    use crate::estimator::fuzzy::{Defuzz, NoRule, SNorm, TNorm, Term};
    let (strides, cells) = grid_strides(terms);
    let out_centres: Vec<f64> =
        def.outputs[0].terms.iter().map(|t| t.as_trapezoid().map_or(0.0, |z| 0.5 * (z[1] + z[2]))).collect();
    let mut cell_rule = vec![usize::MAX; cells];
    let mut c0 = Vec::with_capacity(def.rules.len());
    for (r, rule) in def.rules.iter().enumerate() {
        let cell: usize = rule.antecedent.iter().map(|p| p.term * strides[p.input]).sum();
        cell_rule[cell] = r;
        c0.push(out_centres[rule.consequent[0].1]);
    }
    let centre = if smoothness > 0.0 {
        solve_smooth(&cell_rule, terms, &strides, &c0, cols, ys, smoothness, SMOOTH_RIDGE)
    } else {
        solve_fired(&cell_rule, terms, &c0, cols, ys, ridge)?
    };
    let centre: Vec<f64> = centre.iter().map(|c| c.clamp(-OUTPUT_SPAN + 0.05, OUTPUT_SPAN - 0.05)).collect();
    let mut d = def.clone();
    d.conjunction = TNorm::Prod;
    d.implication = TNorm::Prod;
    let out = &mut d.outputs[0];
    // Each fired rule contributes on its own (MATLAB's Sugeno aggregation).
    out.aggregation = SNorm::Sum;
    out.defuzz = Defuzz::WeightedAverage;
    out.lock_range = true;
    // Nearest-cell coverage makes every cell fire something; should none,
    // the last estimate is kept.
    out.no_rule = NoRule::HoldPrevious;
    // The calibration range maps to ±1; the consequents may lie beyond it.
    out.min = -OUTPUT_SPAN;
    out.max = OUTPUT_SPAN;
    out.terms = centre.iter().enumerate().map(|(r, &c)| Term::constant(format!("r{r}"), c)).collect();
    for (r, rule) in d.rules.iter_mut().enumerate() {
        rule.consequent = vec![(0, r)];
    }
    Ok(d)
}

/// Per sample, the rules its inputs fire and their weights (rule, weight).
fn rule_rows(cell_rule: &[usize], terms: &[usize], cols: &[Vec<f64>], n: usize) -> Vec<Vec<(usize, f64)>> {
    (0..n)
        .map(|k| {
            let x: Vec<f64> = cols.iter().map(|c| c[k]).collect();
            active_cells(&x, terms)
                .into_iter()
                .filter(|&(c, _)| cell_rule[c] != usize::MAX)
                .map(|(c, w)| (cell_rule[c], w))
                .collect()
        })
        .collect()
}

/// Ridge least squares over the rules some sample fires; the others keep
/// their Wang–Mendel (nearest-cell) centres.
fn solve_fired(
    cell_rule: &[usize],
    terms: &[usize],
    c0: &[f64],
    cols: &[Vec<f64>],
    ys: &[f64],
    ridge: f64,
) -> Result<Vec<f64>> {
    use nalgebra::{DMatrix, DVector};
    // Only the rules some sample fires enter the solve, numbered in order of appearance.
    let mut index = vec![usize::MAX; c0.len()];
    let mut fired: Vec<usize> = Vec::new();
    let rows: Vec<Vec<(usize, f64)>> = rule_rows(cell_rule, terms, cols, ys.len())
        .into_iter()
        .map(|row| {
            row.into_iter()
                .map(|(r, w)| {
                    if index[r] == usize::MAX {
                        index[r] = fired.len();
                        fired.push(r);
                    }
                    (index[r], w)
                })
                .collect()
        })
        .collect();
    let m = fired.len();
    let mut ata = DMatrix::<f64>::zeros(m, m);
    let mut aty = DVector::<f64>::zeros(m);
    for (row, &y) in rows.iter().zip(ys) {
        for &(i, wi) in row {
            aty[i] += wi * y;
            for &(j, wj) in row {
                ata[(i, j)] += wi * wj;
            }
        }
    }
    for (i, &r) in fired.iter().enumerate() {
        ata[(i, i)] += ridge;
        aty[i] += ridge * c0[r];
    }
    let solution = ata
        .cholesky()
        .map(|ch| ch.solve(&aty))
        .ok_or_else(|| Error::Other("consequent fit: singular normal equations".into()))?;
    let mut centre = c0.to_vec();
    for (i, &r) in fired.iter().enumerate() {
        centre[r] = solution[i];
    }
    Ok(centre)
}

/// Least squares over every rule with a second-difference penalty along each
/// input axis (weight `smoothness`): where the data leave cells empty (off
/// the rig's manifold, e.g. a car tire whose offsets differ a little from the
/// rig tire's), the consequents continue the fitted surface linearly instead
/// of copying the nearest learned cell. Matrix-free conjugate gradients with
/// a fixed operation order, so the result is deterministic.
#[allow(clippy::too_many_arguments)]
fn solve_smooth(
    cell_rule: &[usize],
    terms: &[usize],
    strides: &[usize],
    c0: &[f64],
    cols: &[Vec<f64>],
    ys: &[f64],
    smoothness: f64,
    ridge: f64,
) -> Vec<f64> {
    let n = c0.len();
    let rows = rule_rows(cell_rule, terms, cols, ys.len());
    // (left, centre, right) rules of every interior cell, per axis.
    let mut triples: Vec<[usize; 3]> = Vec::new();
    for (cell, &r) in cell_rule.iter().enumerate() {
        if r == usize::MAX {
            continue;
        }
        for (i, &nt) in terms.iter().enumerate() {
            let idx = (cell / strides[i]) % nt;
            if idx == 0 || idx + 1 == nt {
                continue;
            }
            let (l, rr) = (cell_rule[cell - strides[i]], cell_rule[cell + strides[i]]);
            if l != usize::MAX && rr != usize::MAX {
                triples.push([l, r, rr]);
            }
        }
    }
    let apply = |c: &[f64], out: &mut [f64]| {
        for (o, &ci) in out.iter_mut().zip(c) {
            *o = ridge * ci;
        }
        for row in &rows {
            let v: f64 = row.iter().map(|&(r, w)| w * c[r]).sum();
            for &(r, w) in row {
                out[r] += w * v;
            }
        }
        for &[l, m, r] in &triples {
            let d = smoothness * (c[l] - 2.0 * c[m] + c[r]);
            out[l] += d;
            out[m] -= 2.0 * d;
            out[r] += d;
        }
    };
    let mut b: Vec<f64> = c0.iter().map(|&c| ridge * c).collect();
    for (row, &y) in rows.iter().zip(ys) {
        for &(r, w) in row {
            b[r] += w * y;
        }
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut x = c0.to_vec();
    let mut ax = vec![0.0; n];
    apply(&x, &mut ax);
    let mut r: Vec<f64> = b.iter().zip(&ax).map(|(b, a)| b - a).collect();
    let mut p = r.clone();
    let mut rr = dot(&r, &r);
    let tol = 1e-24 * dot(&b, &b).max(1e-300);
    let mut ap = vec![0.0; n];
    for _ in 0..20 * n {
        if rr <= tol {
            break;
        }
        apply(&p, &mut ap);
        let alpha = rr / dot(&p, &ap);
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        let rr_new = dot(&r, &r);
        let beta = rr_new / rr;
        for i in 0..n {
            p[i] = r[i] + beta * p[i];
        }
        rr = rr_new;
    }
    x
}

/// Whether a rig condition's lateral force is below `max` of the largest
/// |Fy| the rig saw at that load and speed (the tire is not near its peak).
fn unsaturated(row: &RigRow, all: &[&RigRow], max: f64) -> bool {
    let c = &row.condition;
    let peak = all
        .iter()
        .filter(|r| {
            r.condition.fz == c.fz && r.condition.speed_kmh == c.speed_kmh && r.condition.kappa == c.kappa
        })
        .map(|r| r.fy.abs())
        .fold(0.0, f64::max);
    row.fy.abs() <= max * peak
}

/// Learns the cascade from rig rows, block by block in evaluation order;
/// a block's estimated inputs (α̂, F̂z) are the upstream blocks' outputs on
/// the same rows, as the cascade sees them in the loop.
pub fn learn_cascade(
    rows: &[RigRow],
    settings: &CascadeSettings,
    seed: u64,
    doe: serde_json::Value,
    preset: &str,
) -> Result<Learned> {
    let usable: Vec<&RigRow> = rows.iter().filter(|r| r.has_every_feature()).collect();
    if usable.len() * 2 < rows.len() || usable.is_empty() {
        return Err(InputError::new(
            "<rig data>",
            format!(
                "only {} of {} rig conditions have every feature (the extractor flagged the rest; \
                 `itire rig --out DIR` writes the conditions and their features): a calibration needs \
                 at least half of them",
                usable.len(),
                rows.len()
            ),
        )
        .into());
    }
    let mut train: Vec<&RigRow> = Vec::new();
    let mut test: Vec<&RigRow> = Vec::new();
    for (i, r) in usable.iter().enumerate() {
        if settings.hold_out_every > 0 && i % settings.hold_out_every == 0 {
            test.push(r)
        } else {
            train.push(r)
        }
    }
    let mut blocks: Vec<BlockManifest> = Vec::new();
    let mut defs: Vec<EngineDef> = Vec::new();
    let all_defs: Vec<BlockDef> = settings.blocks.iter().map(|p| p.def.clone()).collect();
    for (index, plan) in settings.blocks.iter().enumerate() {
        let def = &plan.def;
        let stem = block_stem(&all_defs, index);
        let names: Vec<String> = def.inputs.iter().map(|s| s.name()).collect();
        let relative = plan.peaks_above_offset;
        let mut rows_b: Vec<&RigRow> = if plan.free_rolling_only {
            train.iter().copied().filter(|r| r.condition.kappa == 0.0).collect()
        } else {
            train.clone()
        };
        if plan.below_peak_only {
            // Near the force peak α barely moves the forces, and so the strains.
            rows_b.retain(|r| unsaturated(r, &usable, settings.max_utilisation));
        }
        // Upstream estimates on these rows, from the blocks learned so far.
        let upstream = if blocks.is_empty() {
            None
        } else {
            let partial = Manifest {
                format: String::new(),
                doe: serde_json::Value::Null,
                seed,
                sensor_preset: String::new(),
                blocks: blocks.clone(),
                unit_corrections: Vec::new(),
                baseline: None,
                feature_walk: None,
            };
            let c = Cascade::from_parts(partial, defs.clone())?;
            let mut sc = c.scratches();
            Some(rows_b.iter().map(|r| c.evaluate(&r.features, &mut sc).0).collect::<Vec<[f64; 4]>>())
        };
        let raw: Vec<Vec<f64>> = def
            .inputs
            .iter()
            .map(|&src| match src {
                Source::Feature(f) => {
                    rows_b.iter().map(|r| prepare(&r.features, relative)[f.index()]).collect()
                }
                other => match &upstream {
                    Some(u) => u.iter().map(|e| other.from_estimates(e).unwrap_or(f64::NAN)).collect(),
                    None => rows_b
                        .iter()
                        .map(|r| {
                            let truth = Quantity::ALL.map(|q| truth_of(r, q));
                            other.from_estimates(&truth).unwrap_or(f64::NAN)
                        })
                        .collect(),
                },
            })
            .collect();
        let train = &rows_b;
        let input_ranges: Vec<Range> = raw.iter().map(|c| Range::of(c.iter().copied())).collect();
        let output_range = Range::of(train.iter().map(|r| truth_of(r, def.output)));
        let cols: Vec<Vec<f64>> = raw
            .iter()
            .zip(&input_ranges)
            .map(|(c, rg)| c.iter().map(|&v| rg.normalize(v)).collect())
            .collect();
        let ys: Vec<f64> = train.iter().map(|r| output_range.normalize(truth_of(r, def.output))).collect();
        let refs: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
        let name_refs: Vec<&str> = names.iter().map(String::as_str).collect();
        let ls = LearnSettings {
            input_terms: plan.input_terms.clone(),
            output_terms: plan.output_terms,
            conflict: ConflictPolicy::WeightedAverage,
            coverage: CoveragePolicy::NearestCell,
        };
        let learned = wang_mendel_columns(&name_refs, def.output.name(), &refs, &ys, &ls)?;
        let mut engine_def = learned.engine.def().clone();
        if settings.fit_consequents {
            engine_def =
                fit_consequents(&engine_def, &ls.input_terms, &cols, &ys, RIDGE, settings.smoothness)?;
        }
        engine_def.name = format!("{stem}_block");
        blocks.push(BlockManifest {
            def: def.clone(),
            file: format!("{stem}.fis"),
            input_ranges,
            output_range,
            input_terms: ls.input_terms.clone(),
            output_terms: ls.output_terms,
            rules_learned: learned.stats.rules_from_data,
            rules_filled: learned.stats.rules_filled,
            seed_rules: seed_rules(def.output),
            peaks_above_offset: relative,
        });
        defs.push(engine_def);
    }
    let manifest = Manifest {
        format: MANIFEST_FORMAT.into(),
        doe,
        seed,
        sensor_preset: preset.into(),
        blocks,
        unit_corrections: Vec::new(),
        baseline: None,
        feature_walk: FeatureWalk::from_rig(rows),
    };
    // Held-out check (upstream estimates, not truth): each block's row scores
    // the cascade up to it, the whole cascade gives the final figures.
    // (unsaturated() scans every row, so the flags are worked out once.)
    let test_free: Vec<bool> = test
        .iter()
        .map(|r| r.condition.kappa == 0.0 && unsaturated(r, &usable, settings.max_utilisation))
        .collect();
    let score = |n: usize| -> Result<[[ErrorAccumulator; 4]; 3]> {
        let partial = Manifest { blocks: manifest.blocks[..n].to_vec(), ..manifest.clone() };
        let cascade = Cascade::from_parts(partial, defs[..n].to_vec())?;
        let mut scratch = cascade.scratches();
        let [mut learning, mut held, mut held_free] = [[ErrorAccumulator::default(); 4]; 3];
        let push = |acc: &mut [ErrorAccumulator; 4], r: &RigRow, e: &[f64; 4]| {
            for q in Quantity::ALL {
                acc[q as usize].push(truth_of(r, q), e[q as usize]);
            }
        };
        for r in &train {
            push(&mut learning, r, &cascade.evaluate(&r.features, &mut scratch).0);
        }
        for (r, &free) in test.iter().zip(&test_free) {
            let (e, _) = cascade.evaluate(&r.features, &mut scratch);
            push(&mut held, r, &e);
            if free {
                push(&mut held_free, r, &e);
            }
        }
        Ok([learning, held, held_free])
    };
    let mut report = String::from(
        "| block | inputs | terms | rules learned (+filled) | seed's rules | E learning | E held out | E held out, κ = 0, unsaturated |\n|---|---|---|---:|---:|---:|---:|---:|\n",
    );
    let mut whole = None;
    for (i, bm) in manifest.blocks.iter().enumerate() {
        let q = bm.def.output as usize;
        let [learning, held, held_free] = score(i + 1)?;
        whole = Some((held, held_free));
        let _ = writeln!(
            report,
            "| {} | {} | {:?} → {} | {} (+{}) | {} | {:.4} | {:.4} | {:.4} |",
            bm.file.trim_end_matches(".fis"),
            bm.def.inputs.iter().map(|s| s.name()).collect::<Vec<_>>().join(", "),
            bm.input_terms,
            bm.output_terms,
            bm.rules_learned,
            bm.rules_filled,
            bm.seed_rules,
            learning[q].normalized_error(),
            held[q].normalized_error(),
            held_free[q].normalized_error()
        );
    }
    let (acc, acc_free) = whole.ok_or_else(|| Error::Other("a cascade without blocks".into()))?;
    let _ = writeln!(report, "\n{} rig conditions for learning, {} held out.", train.len(), test.len());
    Ok(Learned { manifest, defs, report, held_out: acc, held_out_free_rolling: acc_free })
}

/// Normalized errors of a cascade on rig rows (α, Fz, Fx, Fy): all rows, and
/// those below the force peak (where α is observable).
pub fn score_on_rig(cascade: &Cascade, rows: &[RigRow], max_utilisation: f64) -> [[ErrorAccumulator; 4]; 2] {
    let usable: Vec<&RigRow> = rows.iter().filter(|r| r.has_every_feature()).collect();
    let mut scratch = cascade.scratches();
    let mut acc = [[ErrorAccumulator::default(); 4]; 2];
    for r in &usable {
        let (e, _) = cascade.evaluate(&r.features, &mut scratch);
        let below_peak = unsaturated(r, &usable, max_utilisation);
        for q in Quantity::ALL {
            acc[0][q as usize].push(truth_of(r, q), e[q as usize]);
            if below_peak {
                acc[1][q as usize].push(truth_of(r, q), e[q as usize]);
            }
        }
    }
    acc
}

/// Span check of one car tire on the rig: a few loads and speeds in straight
/// running, at ±2° slip and at ±2 % slip ratio, the same conditions for the
/// calibration tire. First one gain per feature (least squares through the
/// origin) maps the unit's features onto the calibration tire's (an affine
/// map per feature fitted worse in the loop); per feature rather than per
/// gauge, because units differ in more than gauge gain (strain amplitudes,
/// edge width, load transfer) and each feature feels those differently. Then
/// the cascade runs on the unit's corrected features, and a gain and offset
/// per reported quantity (least squares onto the calibration tire's
/// estimates) take out what the feature gains leave. Three speeds, because
/// units differ in their speed sensitivity too. Last, the reported Fz gets a
/// table of what its affine map leaves in straight running, along the load
/// and the wheel's spin rate (`fz_residual_table`). Uses rig features only.
pub fn span_check(
    tire: &crate::tire::TireParams,
    sensor: &SensorConfig,
    unit: &str,
    pressure_bar: f64,
    seed: u64,
    cascade: &Cascade,
) -> UnitCorrection {
    // Within the learning DOE and the car's envelope (|κ| ≤ 0.003 measured):
    // slip ratios of ±0.02 here, outside both, had put the fits where the
    // cascade extrapolates (in-loop Fz geometric mean 0.065 against 0.058).
    let mut conditions = Vec::new();
    for speed_kmh in SPAN_CHECK_SPEEDS_KMH {
        for fz in [500.0, 1000.0, 1500.0, 2000.0] {
            for (alpha_deg, kappa) in [
                (-2.0, 0.0),
                (-0.5, 0.0),
                (0.0, 0.0),
                (0.5, 0.0),
                (2.0, 0.0),
                (0.0, -0.004),
                (0.0, -0.002),
                (0.0, 0.002),
                (0.0, 0.004),
            ] {
                conditions.push(RigCondition {
                    pressure_bar,
                    fz,
                    speed_kmh,
                    alpha_deg,
                    kappa,
                    gamma_deg: 0.0,
                });
            }
        }
    }
    let run_unit = |label: &str, conditions: &[RigCondition], first_index: usize| -> Vec<RigRow> {
        let s = RigSettings { seed, unit: label.into(), ..Default::default() };
        let mf = crate::tire::MagicFormula::new(
            rig::tire_sample(tire, &sensor.variation, label),
            Default::default(),
        );
        conditions
            .iter()
            .enumerate()
            .map(|(i, c)| rig::run_condition(&mf, sensor, &s, c, first_index + i))
            .collect()
    };
    let master = run_unit("rig", &conditions, 10_000);
    let car = run_unit(unit, &conditions, 10_000);
    let mut c = UnitCorrection::identity(unit);
    for (i, gain) in c.gain.iter_mut().enumerate() {
        let (num, den) = master
            .iter()
            .zip(&car)
            .map(|(m, u)| (m.features[i], u.features[i]))
            .filter(|(m, u)| m.is_finite() && u.is_finite())
            .fold((0.0, 0.0), |(n, d), (m, u)| (n + m * u, d + u * u));
        if den > 0.0 {
            *gain = num / den;
        }
    }
    // Each reported output of the unit onto a reference at the same
    // conditions. Fz onto the load the rig applied, which also takes out the
    // cascade's own Fz error where the car runs (a few N; in-loop Fz
    // geometric mean 0.057 → 0.051). Fx and Fy onto the calibration tire's
    // estimates: onto the rig's forces their fits were worse (Fx 0.19 →
    // 0.25). A reported block's output is the cascade's value of its
    // quantity, so one evaluation per condition serves every block.
    let mut scratch = cascade.scratches();
    let estimates: Vec<([f64; 4], [f64; 4])> = master
        .iter()
        .zip(&car)
        .filter(|(m, u)| m.features.iter().chain(&u.features).all(|v| v.is_finite()))
        .map(|(m, u)| {
            let (mut reference, _) = cascade.evaluate(&m.features, &mut scratch);
            reference[Quantity::Fz as usize] = truth_of(u, Quantity::Fz);
            let (unit_estimate, _) = cascade.evaluate(&c.features(&u.features), &mut scratch);
            (unit_estimate, reference)
        })
        .collect();
    let defs: Vec<BlockDef> = cascade.defs().cloned().collect();
    for (i, def) in defs.iter().enumerate() {
        let q = def.output as usize;
        let fit = if is_reported(&defs, i) && CORRECTED.contains(&def.output) {
            affine_fit(&estimates.iter().map(|(u, m)| (u[q], m[q])).collect::<Vec<_>>())
        } else {
            None
        };
        c.blocks.push(fit.unwrap_or(OutputCorrection::IDENTITY));
    }
    if let Some(d) = cascade.drift_blocks() {
        c.drift_zero = drift_zero(cascade, &c, d, &car);
    }
    fz_residual_table(cascade, &mut c, &defs, &run_unit(unit, &fz_table_conditions(pressure_bar), 20_000));
    c
}

/// Straight-running loads of the reported Fz's residual table [N]: first
/// knot and spacing. The spacing is below the Fz blocks' term spacing, whose
/// ripple (±5 N, where each unit's features fall between the terms) the
/// affine map cannot take out.
const FZ_TABLE_FIRST: f64 = 400.0;
const FZ_TABLE_STEP: f64 = 100.0;
/// Speeds of the span check's conditions [km/h], and of the Fz table's rows.
const SPAN_CHECK_SPEEDS_KMH: [f64; RESIDUAL_SPEEDS] = [30.0, 55.0, 80.0];

/// The table's rig conditions: straight running at every knot's load and speed.
fn fz_table_conditions(pressure_bar: f64) -> Vec<RigCondition> {
    let mut out = Vec::new();
    for k in 0..RESIDUAL_KNOTS {
        for speed_kmh in SPAN_CHECK_SPEEDS_KMH {
            out.push(RigCondition {
                pressure_bar,
                fz: FZ_TABLE_FIRST + k as f64 * FZ_TABLE_STEP,
                speed_kmh,
                alpha_deg: 0.0,
                kappa: 0.0,
                gamma_deg: 0.0,
            });
        }
    }
    out
}

/// Adds to the reported Fz's correction a table of what it leaves in
/// straight running on the rig (`rows`, the unit at [`fz_table_conditions`]): the
/// applied load minus the corrected estimate, per load and speed, read at the
/// corrected estimate and the wheel's spin rate (the spin rates of the rows:
/// their means over the loads).
fn fz_residual_table(cascade: &Cascade, c: &mut UnitCorrection, defs: &[BlockDef], rows: &[RigRow]) {
    let Some(k) = (0..defs.len()).rev().find(|&i| is_reported(defs, i) && defs[i].output == Quantity::Fz)
    else {
        return;
    };
    let mut scratch = cascade.scratches();
    let mut residual = [[0.0; RESIDUAL_KNOTS]; RESIDUAL_SPEEDS];
    let mut spin = [0.0; RESIDUAL_SPEEDS];
    // Rows come load by load, each at every speed (fz_table_conditions).
    for (i, r) in rows.iter().enumerate() {
        let (load, speed) = (i / RESIDUAL_SPEEDS, i % RESIDUAL_SPEEDS);
        let (e, _) = cascade.evaluate_corrected(&c.features(&r.features), &mut scratch, &c.blocks, r.spin);
        let value = r.condition.fz - e[Quantity::Fz as usize];
        if !(value.is_finite() && r.spin.is_finite()) {
            return;
        }
        residual[speed][load] = value;
        spin[speed] += r.spin / RESIDUAL_KNOTS as f64;
    }
    c.blocks[k].table = Some(ResidualTable { x0: FZ_TABLE_FIRST, dx: FZ_TABLE_STEP, spin, residual });
}

/// The unit's straight-running (α = 0, κ = 0) difference of its offsets' Fy
/// and its reported Fy on the rig, where nothing has drifted: what the drift
/// tracker must hold it to.
fn drift_zero(cascade: &Cascade, c: &UnitCorrection, d: DriftBlocks, car: &[RigRow]) -> f64 {
    let mut scratch = cascade.scratches();
    let mut outputs = vec![f64::NAN; cascade.defs().count()];
    let mut n = 0usize;
    let mut sum = 0.0;
    for u in car.iter().filter(|u| u.condition.alpha_deg == 0.0 && u.condition.kappa == 0.0) {
        if !u.has_every_feature() {
            continue;
        }
        cascade.evaluate_with(
            &c.features(&u.features),
            &mut scratch,
            &c.blocks,
            u.spin,
            &[],
            outputs.len(),
            &mut outputs,
        );
        let v = d.difference(&outputs, &c.blocks, 0.0, u.spin);
        if v.is_finite() {
            sum += v;
            n += 1;
        }
    }
    if n > 0 { sum / n as f64 } else { 0.0 }
}

/// The quantities whose reported value the span check corrects. Not α: in
/// the sweep its correction made α worse at 1 kHz (geometric mean of the
/// Table 1 cells 0.17 → 0.24) and no better at 20 kHz.
const CORRECTED: [Quantity; 3] = [Quantity::Fz, Quantity::Fx, Quantity::Fy];

/// Least-squares y = gain · x + offset over (x, y) pairs; None when x does
/// not vary (nothing to fit a gain to) or the gain comes out non-positive.
fn affine_fit(pairs: &[(f64, f64)]) -> Option<OutputCorrection> {
    let n = pairs.len() as f64;
    if pairs.len() < 3 {
        return None;
    }
    let mx = pairs.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pairs.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pairs.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pairs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pairs.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx.is_nan() || sxx <= 1e-12 * syy.max(f64::MIN_POSITIVE) {
        return None;
    }
    let gain = sxy / sxx;
    (gain > 0.0 && gain.is_finite()).then_some(OutputCorrection { gain, offset: my - gain * mx, table: None })
}

pub fn run_calibrate(a: &CalibrateArgs) -> Result<()> {
    let vehicle = a.vehicle.clone().unwrap_or_else(default_vehicle_path);
    let model = VehicleModel::load(&vehicle)?;
    let sensor = crate::scenario::sensor_config(&vehicle, &model.config.sensor, a.sensor.as_deref())?;
    let out = match &a.out {
        Some(o) => o.clone(),
        None => match &model.config.estimator {
            Some(e) => crate::scenario::estimator_dir(
                &model.base_dir.join(&e.dir),
                &model.config.sensor,
                a.sensor.as_deref(),
            ),
            None => {
                return Err(Error::usage(format!(
                    "--in-place: {} names no estimator folder ([estimator] dir); give --out DIR",
                    vehicle.display()
                )));
            }
        },
    };
    // Every axle's rig data is found before anything is learned.
    let rig_csvs: Option<Vec<PathBuf>> = a
        .rig
        .as_ref()
        .map(|path| AXLE_DIRS.iter().map(|axle| rig_csv_of(path, axle)).collect::<Result<_, _>>())
        .transpose()?;
    // One calibration per axle's tire: the car runs different front and rear tires.
    for (axle, dir) in AXLE_DIRS.iter().enumerate() {
        let wheels = if axle == 0 { [Wheel::L1, Wheel::R1] } else { [Wheel::L2, Wheel::R2] };
        let tire = model.tire_params(wheels[0]);
        let pressure_bar = model.pressure(wheels[0]) / 1e5;
        let doe = Doe::vehicle(pressure_bar);
        let rows = match &rig_csvs {
            Some(csvs) => rig::from_csv(&csvs[axle])?,
            None => {
                let settings = RigSettings { seed: a.seed, ..Default::default() };
                let pb = progress(doe.conditions().len() as u64, &format!("rig, {dir} tire"));
                let rows = rig::run_doe(tire, &sensor, &doe, &settings, Some(&pb));
                pb.finish_and_clear();
                rows
            }
        };
        let trends = FeatureTrends::fit(&rows)?;
        let axle_dir = out.join(dir);
        if a.trends_only {
            crate::error::create_dir_all(&axle_dir)?;
            trends.save(&axle_dir)?;
            eprintln!("wrote {} ({})", axle_dir.join(TRENDS_FILE).display(), trends.summary());
            continue;
        }
        let doe_json = match &rig_csvs {
            Some(csvs) => {
                serde_json::json!({ "rig_csv": csvs[axle].display().to_string(), "conditions": rows.len() })
            }
            None => serde_json::to_value(&doe).unwrap_or_default(),
        };
        let architecture = a
            .cascade
            .or_else(|| model.config.estimator.as_ref().map(|e| e.cascade_for(&sensor.preset)))
            .unwrap_or_default();
        let settings = CascadeSettings::new(architecture);
        let mut learned = learn_cascade(&rows, &settings, a.seed, doe_json, &sensor.preset)?;
        // Conditions between the learning levels, with their own noise.
        let off_grid = match &rig_csvs {
            Some(_) => None,
            None => {
                let mid = doe.midpoints();
                let rig_settings = RigSettings { seed: a.seed + 1, ..Default::default() };
                let pb = progress(mid.conditions().len() as u64, &format!("off-grid check, {dir} tire"));
                let rows = rig::run_doe(tire, &sensor, &mid, &rig_settings, Some(&pb));
                pb.finish_and_clear();
                let cascade = Cascade::from_parts(learned.manifest.clone(), learned.defs.clone())?;
                Some((mid.conditions().len(), score_on_rig(&cascade, &rows, settings.max_utilisation)))
            }
        };
        let uncorrected = Cascade::from_parts(learned.manifest.clone(), learned.defs.clone())?;
        for w in wheels {
            let correction = span_check(tire, &sensor, w.name(), pressure_bar, a.seed, &uncorrected);
            learned.manifest.unit_corrections.push(correction);
        }
        let alpha: Vec<f64> = rows.iter().map(|r| r.condition.alpha_deg.to_radians()).collect();
        let fz: Vec<f64> = rows.iter().map(|r| r.condition.fz).collect();
        let fy: Vec<f64> = rows.iter().map(|r| r.fy).collect();
        let fit = PacejkaFit::fit(&alpha, &fz, &fy, &FitOptions::default())?;
        learned.manifest.baseline = Some(fit.model);
        if a.in_place {
            eprintln!("overwriting the vehicle's estimator in {}", axle_dir.display());
        }
        Cascade::save(&axle_dir, &learned.manifest, &learned.defs)?;
        trends.save(&axle_dir)?;
        crate::outln!(
            "# {} tire ({})\n",
            dir,
            if axle == 0 { &model.config.tires.front_file } else { &model.config.tires.rear_file }
        )?;
        if let Some(s) = rig::tire_sample_scaling(&sensor.variation, "rig") {
            crate::outln!(
                "The rig's calibration tire is another sample of this tire: LKX ×{:.4}, LKY ×{:.4}, LMUX ×{:.4}, \
                 LMUY ×{:.4} against the file.\n",
                s[0],
                s[1],
                s[2],
                s[3]
            )?;
        }
        crate::outln!("{}", learned.report)?;
        if let Some(w) = &learned.manifest.feature_walk {
            crate::outln!("{}", w.summary())?;
        }
        if let Some((n, [all, below_peak])) = &off_grid {
            let e = |acc: &[ErrorAccumulator; 4]| {
                Quantity::ALL.map(|q| format!("{:.4}", acc[q as usize].normalized_error())).join(" / ")
            };
            crate::outln!(
                "Off the learning grid ({n} conditions at the mid-points of every level, own noise), \
                 E for α / Fz / Fx / Fy: {} (below the force peak: {}).\n",
                e(all),
                e(below_peak)
            )?;
        }
        crate::outln!(
            "Span check of the car's tires (gain per feature: {}; then gain, offset per block: {}):\n",
            Feature::ALL.map(|f| f.name()).join(" / "),
            learned
                .manifest
                .blocks
                .iter()
                .map(|b| b.file.trim_end_matches(".fis"))
                .collect::<Vec<_>>()
                .join(" / ")
        )?;
        for c in &learned.manifest.unit_corrections {
            crate::outln!(
                "- {}: {}; {}",
                c.unit,
                c.gain.map(|g| format!("{g:.4}")).join(" / "),
                c.blocks
                    .iter()
                    .map(|o| format!("{:.4}, {:.4}", o.gain, o.offset))
                    .collect::<Vec<_>>()
                    .join(" / ")
            )?;
            for t in c.blocks.iter().filter_map(|o| o.table.as_ref()) {
                let last = t.x0 + (RESIDUAL_KNOTS - 1) as f64 * t.dx;
                let rows = t.residual.iter().zip(&t.spin).map(|(r, spin)| {
                    let (lo, hi) =
                        r.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
                    format!("{lo:+.1} … {hi:+.1} N at {spin:.1} rad/s")
                });
                crate::outln!(
                    "  Fz residual table, {:.0}–{last:.0} N: {}",
                    t.x0,
                    rows.collect::<Vec<_>>().join("; ")
                )?;
            }
        }
        crate::outln!("\nPacejka-fit baseline (seed Eq. 9, as its Table 2):\n\n{}", fit.to_markdown())?;
        crate::outln!("Rig feature trends for `--protocol seed` ({TRENDS_FILE}): {}.\n", trends.summary())?;
        eprintln!("wrote {}", axle_dir.join(MANIFEST).display());
    }
    Ok(())
}
