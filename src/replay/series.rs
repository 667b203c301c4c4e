//! Reading a per-wheel tire-state time series from a CSV file through a
//! column map, and resampling it to the co-simulation's step.
//!
//! Reads are bounded: a file larger than [`MAX_FILE_BYTES`] or with a line
//! longer than [`MAX_LINE_BYTES`] is refused before its contents are used.
//! Every cell the map names must be a finite number and time must increase;
//! errors name the file, the line and the column.
//!
//! Resampling: a series whose every interval is the step (within 1 ns) is
//! used at its own instants, value for value. Any other series is
//! interpolated linearly, column by column, onto t₀ + k·h (h = 1 ms) up to
//! its last instant; no filter is applied (a finer series is sampled at the
//! step). Quantities the file does not give are derived where the intelligent
//! tire needs them ([`Derivation`]).

use super::columns::{ColumnMap, Convention, Field};
use crate::error::{InputError, Result, num};
use crate::record::csv::tire_state;
use crate::tire::{MountedTire, SlipInput};
use crate::types::{TireState, Wheel};
use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};

/// The largest CSV file read \[bytes]: 1 GiB (itire's own `timeseries.csv`
/// holds about 2.2 kB per 1 ms step, 480 s of a run).
pub const MAX_FILE_BYTES: u64 = 1 << 30;
/// The longest line read \[bytes].
pub const MAX_LINE_BYTES: usize = 1 << 20;

fn too_large(path: &Path, cap: u64) -> InputError {
    InputError::new(path, format!("larger than the {} bytes itire reads from one file", cap))
}

/// A CSV file read line by line, within [`MAX_FILE_BYTES`] and
/// [`MAX_LINE_BYTES`]. Cells are split at the delimiter, trimmed, and
/// stripped of enclosing double quotes (no quoted delimiters).
pub struct CsvReader {
    path: PathBuf,
    reader: std::io::BufReader<std::io::Take<std::fs::File>>,
    delimiter: u8,
    /// 1-based number of the last line read.
    pub line: usize,
    read_bytes: u64,
}

impl CsvReader {
    /// A reader of `path`; `delimiter` is one ASCII byte (`,`, `;`, tab).
    pub fn open(path: &Path, delimiter: u8) -> Result<CsvReader, InputError> {
        let file =
            std::fs::File::open(path).map_err(|e| InputError::new(path, format!("cannot read: {e}")))?;
        if file.metadata().is_ok_and(|m| m.is_dir()) {
            return Err(InputError::new(path, "is a folder: expected a CSV file"));
        }
        Ok(CsvReader {
            path: path.to_path_buf(),
            reader: std::io::BufReader::with_capacity(1 << 16, file.take(MAX_FILE_BYTES + 1)),
            delimiter,
            line: 0,
            read_bytes: 0,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// An error at the last line read, in `column`.
    pub fn error(&self, column: &str, message: impl Into<String>) -> InputError {
        InputError::new(&self.path, message).at_line(self.line).field(column)
    }

    /// Reads the next line into `bytes` (without its line ending); false at
    /// the end.
    fn read_line(&mut self, bytes: &mut Vec<u8>) -> Result<bool, InputError> {
        bytes.clear();
        let cap = MAX_LINE_BYTES as u64 + 2;
        let n = (&mut self.reader)
            .take(cap)
            .read_until(b'\n', bytes)
            .map_err(|e| InputError::new(&self.path, format!("cannot read: {e}")))?;
        if n == 0 {
            return Ok(false);
        }
        self.line += 1;
        self.read_bytes += n as u64;
        if self.read_bytes > MAX_FILE_BYTES {
            return Err(too_large(&self.path, MAX_FILE_BYTES));
        }
        while matches!(bytes.last(), Some(b'\n' | b'\r')) {
            bytes.pop();
        }
        if bytes.len() > MAX_LINE_BYTES {
            return Err(InputError::new(
                &self.path,
                format!("longer than {MAX_LINE_BYTES} bytes: not a CSV row"),
            )
            .at_line(self.line));
        }
        Ok(true)
    }

    /// The next non-empty line into `row`, split into cells; false at the end.
    pub fn next_row(&mut self, row: &mut Row) -> Result<bool, InputError> {
        loop {
            if !self.read_line(&mut row.bytes)? {
                return Ok(false);
            }
            if row.bytes.iter().all(u8::is_ascii_whitespace) {
                continue;
            }
            if self.line == 1 && row.bytes.starts_with(BOM) {
                row.bytes.drain(..BOM.len());
            }
            // The delimiter is one ASCII byte: a plain scan beats a search
            // per cell (cells are ~20 bytes).
            row.cells.clear();
            let mut start = 0;
            for (i, &b) in row.bytes.iter().enumerate() {
                if b == self.delimiter {
                    row.cells.push((start, i));
                    start = i + 1;
                }
            }
            row.cells.push((start, row.bytes.len()));
            return Ok(true);
        }
    }

    /// [`Self::next_row`] of a table `width` cells wide: a row of another
    /// width is refused at its line.
    pub fn next_table_row(&mut self, row: &mut Row, width: usize) -> Result<bool, InputError> {
        if !self.next_row(row)? {
            return Ok(false);
        }
        if row.len() != width {
            return Err(InputError::new(
                &self.path,
                format!("{} cells, expected {width} as in the header", row.len()),
            )
            .at_line(self.line));
        }
        Ok(true)
    }
}

/// The UTF-8 byte order mark some tools write at a file's start.
const BOM: &[u8] = "\u{feff}".as_bytes();

/// One row of a CSV file: its bytes and its cells' byte ranges. Only the
/// cells read are decoded (as UTF-8).
#[derive(Debug, Default)]
pub struct Row {
    bytes: Vec<u8>,
    cells: Vec<(usize, usize)>,
}

impl Row {
    pub fn len(&self) -> usize {
        self.cells.len()
    }
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }
    /// Cell `i`, trimmed and without enclosing double quotes ("\u{fffd}"
    /// when it is not UTF-8 text).
    pub fn cell(&self, i: usize) -> &str {
        let (a, b) = self.cells[i];
        let c = std::str::from_utf8(&self.bytes[a..b]).unwrap_or("\u{fffd}").trim();
        c.strip_prefix('"').and_then(|c| c.strip_suffix('"')).unwrap_or(c)
    }
    /// All cells (a header).
    pub fn cells(&self) -> Vec<String> {
        (0..self.len()).map(|i| self.cell(i).to_string()).collect()
    }
}

/// A cell as a finite number; the error names the line and the column.
pub fn parse_number(r: &CsvReader, column: &str, cell: &str, unit: &str) -> Result<f64, InputError> {
    if cell.is_empty() {
        return Err(r.error(column, format!("empty cell: expected a number [{unit}]")));
    }
    match cell.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(r.error(column, format!("`{cell}` is not a finite number [{unit}]"))),
        Err(_) => {
            let shown: String = cell.chars().take(40).collect();
            Err(r.error(column, format!("`{shown}` is not a number (expected a number [{unit}])")))
        }
    }
}

/// The header's index of each name, or an error naming the missing one.
pub fn column_index(r: &CsvReader, header: &[String], name: &str, what: &str) -> Result<usize, InputError> {
    header.iter().position(|h| h == name).ok_or_else(|| {
        let near = header.iter().find(|h| h.eq_ignore_ascii_case(name)).map(|h| format!(" (there is `{h}`)"));
        InputError::new(r.path(), format!("missing column: {what}{}", near.unwrap_or_default()))
            .at_line(1)
            .field(name)
    })
}

/// What the replay derives from the vehicle for quantities the file does
/// not give: the inflation pressure from the vehicle file, the effective
/// rolling radius and the friction coefficients from the wheel's Magic
/// Formula at the state's load and slip, the camber 0, the spin rate from
/// the spin angle or from Vx, Re and κ (ω = Vx(1 + κ)/Re, ISO-W's κ), the
/// spin angle from ω integrated (trapezoid from 0), Vx from ω.
pub struct Derivation {
    tires: [MountedTire; 4],
    pressure: [f64; 4],
}

impl Derivation {
    /// From each wheel's tire as mounted (L1, R1, L2, R2) and its inflation
    /// pressure \[Pa].
    pub fn new(tires: [MountedTire; 4], pressure: [f64; 4]) -> Derivation {
        Derivation { tires, pressure }
    }
}

/// Which instants the states are given at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Grid {
    /// The file's own rows (already at the step).
    Rows,
    /// t₀ + k·h, k = 0 ..= last.
    Resampled { t0: f64, step: f64, last: usize },
}

/// A tire-state time series of the four wheels, converted to ISO-W and SI.
pub struct Series {
    pub path: PathBuf,
    pub map: ColumnMap,
    /// Data rows read.
    pub rows: usize,
    t: Vec<f64>,
    /// Per wheel and field ([`Field::index`]): the column, when given.
    given: [[Option<Vec<f64>>; 17]; 4],
    pub grid: Grid,
}

/// What the caller needs of the series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Need {
    /// α, Fz, Fx, Fy (scoring).
    Scored,
    /// Those and a spin source: the spin angle, ω or Vx (the intelligent tire).
    Sensed,
}

const SCORED: [Field; 4] = [Field::Alpha, Field::Fz, Field::Fx, Field::Fy];

impl Series {
    /// Reads `path` through `map`; `step` is the co-simulation's step \[s],
    /// `max_duration` the longest series \[s].
    pub fn read(path: &Path, map: &ColumnMap, need: Need, step: f64, max_duration: f64) -> Result<Series> {
        for f in SCORED {
            if map.get(f).is_none() {
                return Err(InputError::new(
                    &map.path,
                    format!("the column map names no column for {}: α, Fz, Fx and Fy are needed", f.name()),
                )
                .into());
            }
        }
        if need == Need::Sensed
            && [Field::SpinAngle, Field::Omega, Field::Vx].iter().all(|&f| map.get(f).is_none())
        {
            return Err(InputError::new(
                &map.path,
                "the column map names no spin source: map spin_angle, omega, or vx (the spin then follows \
                 from Vx and the effective rolling radius)",
            )
            .into());
        }
        let mut r = CsvReader::open(path, map.delimiter)?;
        let mut row = Row::default();
        if !r.next_row(&mut row)? {
            return Err(InputError::new(path, "empty file: expected a header row and data rows").into());
        }
        let header = row.cells();
        let what = format!(
            "the time column of the column map {} (a file in another layout needs its own map: --columns)",
            map.path.display()
        );
        let time_col = column_index(&r, &header, &map.time_column, &what)?;
        // (field, wheel, column index, factor)
        let mut slots = Vec::new();
        for q in &map.quantities {
            for w in Wheel::ALL {
                let name = &q.columns[w.index()];
                let what = format!("{} of {w} in the column map {}", q.field.name(), map.path.display());
                slots.push((q.field, w, column_index(&r, &header, name, &what)?, q.factor));
            }
        }
        let mut t: Vec<f64> = Vec::new();
        let mut data: Vec<Vec<f64>> = vec![Vec::new(); slots.len()];
        for _ in 0..map.skip_rows {
            r.next_row(&mut row)?;
        }
        let unit_of = |field: Field| map.get(field).map_or("", |q| q.unit.as_str());
        let time_unit = if map.time_factor == 1.0 { "s" } else { "ms" };
        while r.next_table_row(&mut row, header.len())? {
            let ti = parse_number(&r, &map.time_column, row.cell(time_col), time_unit)? * map.time_factor;
            if let Some(&prev) = t.last()
                && ti <= prev
            {
                return Err(r
                    .error(
                        &map.time_column,
                        format!(
                            "time {} s is not after the row before's {} s: time must increase from row to row",
                            num(ti),
                            num(prev)
                        ),
                    )
                    .into());
            }
            if let Some(&t0) = t.first()
                && ti - t0 > max_duration
            {
                return Err(r
                    .error(
                        &map.time_column,
                        format!(
                            "the series spans more than {} s (from {} s): split it",
                            num(max_duration),
                            num(t0)
                        ),
                    )
                    .into());
            }
            t.push(ti);
            for (j, &(field, _, col, factor)) in slots.iter().enumerate() {
                let name = &header[col];
                data[j].push(parse_number(&r, name, row.cell(col), unit_of(field))? * factor);
            }
        }
        if t.len() < 2 {
            return Err(InputError::new(
                path,
                format!("{} data row(s): expected at least two (a series over time)", t.len()),
            )
            .into());
        }
        let mut given: [[Option<Vec<f64>>; 17]; 4] = Default::default();
        for ((field, w, _, _), column) in slots.iter().zip(data) {
            given[w.index()][field.index()] = Some(column);
        }
        turn_vehicle_axes(map, &mut given);
        let grid = if t.windows(2).all(|p| (p[1] - p[0] - step).abs() <= 1e-9) {
            Grid::Rows
        } else {
            let last = ((t[t.len() - 1] - t[0]) / step + 1e-9).floor() as usize;
            if last == 0 {
                return Err(InputError::new(
                    path,
                    format!(
                        "the series spans {} s, less than one step of {} s",
                        num(t[t.len() - 1] - t[0]),
                        step
                    ),
                )
                .into());
            }
            Grid::Resampled { t0: t[0], step, last }
        };
        let series = Series { path: path.to_path_buf(), map: map.clone(), rows: t.len(), t, given, grid };
        series.check_signs()?;
        Ok(series)
    }

    /// The number of instants the states are given at.
    pub fn len(&self) -> usize {
        match self.grid {
            Grid::Rows => self.t.len(),
            Grid::Resampled { last, .. } => last + 1,
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn duration(&self) -> f64 {
        self.t[self.t.len() - 1] - self.t[0]
    }
    pub fn resampled(&self) -> bool {
        self.grid != Grid::Rows
    }

    /// Refuses signs no convention can mean (a negative load, backward spin
    /// or travel) and names the column: a wrong `convention` or `negate` in
    /// the map.
    fn check_signs(&self) -> Result<()> {
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        for w in Wheel::ALL {
            for (field, what) in [
                (
                    Field::Fz,
                    "the load is negative: itire's Fz is positive when the tire is loaded (ISO-W, z up)",
                ),
                (Field::Omega, "the spin rate is negative: itire counts ω positive when rolling forward"),
                (Field::Vx, "the wheel moves backward: itire replays forward travel"),
            ] {
                if let Some(v) = &self.given[w.index()][field.index()]
                    && mean(v) < 0.0
                {
                    let q = self.map.get(field).expect("a given column is mapped");
                    return Err(InputError::new(
                        &self.path,
                        format!(
                            "{what} (mean {} in SI units after the map's unit and {} convention): set \
                             `negate = true` on {} in {} if the file counts it the other way",
                            num(mean(v)),
                            q.convention.name(),
                            field.name(),
                            self.map.path.display()
                        ),
                    )
                    .field(&q.columns[w.index()])
                    .into());
                }
            }
        }
        Ok(())
    }

    /// Wheels whose Fy rises with α over the series: ISO-W gives Fy < 0 for
    /// α > 0, so the map's convention for one of them is likely wrong.
    pub fn sign_warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        for w in Wheel::ALL {
            let g = &self.given[w.index()];
            let (Some(a), Some(fy)) = (&g[Field::Alpha.index()], &g[Field::Fy.index()]) else { continue };
            let n = a.len() as f64;
            let (ma, mf) = (a.iter().sum::<f64>() / n, fy.iter().sum::<f64>() / n);
            let cov: f64 = a.iter().zip(fy).map(|(x, y)| (x - ma) * (y - mf)).sum();
            let spread = a.iter().map(|x| (x - ma).abs()).fold(0.0, f64::max);
            if cov > 0.0 && spread > 0.2f64.to_radians() {
                out.push(format!(
                    "{w}: Fy rises with α in {} (ISO-W: α > 0 gives Fy < 0): check the conventions of alpha and fy \
                     in {}",
                    self.path.display(),
                    self.map.path.display()
                ));
            }
        }
        out
    }

    /// The states of the four wheels at every instant of the grid, in
    /// order. With `derive`, the quantities the file does not give are
    /// derived ([`Derivation`]); without, they are NaN.
    pub fn states<'a>(&'a self, derive: Option<&'a Derivation>) -> States<'a> {
        States { series: self, derive, k: 0, segment: 0, last: None }
    }

    /// The mean Vx of the four wheels at the first instant [km/h], rounded
    /// (None when Vx is neither given nor derived).
    pub fn initial_speed_kmh(&self, derive: Option<&Derivation>) -> Option<f64> {
        let first = self.states(derive).next()?;
        let v = first.iter().map(|s| s.vx).sum::<f64>() / 4.0 * 3.6;
        v.is_finite().then(|| v.round())
    }
}

/// ISO 8855 (vehicle axes): Fx, Fy and Vx, Vy turned into the wheel's axes
/// by the road-wheel steer angle (both of a pair and the steer angle are
/// mapped: [`ColumnMap::load`] checks it).
fn turn_vehicle_axes(map: &ColumnMap, given: &mut [[Option<Vec<f64>>; 17]; 4]) {
    for (a, b) in [(Field::Fx, Field::Fy), (Field::Vx, Field::Vy)] {
        if map.get(a).is_none_or(|q| q.convention != Convention::Iso8855) {
            continue;
        }
        for g in given.iter_mut() {
            let steer = g[Field::Steer.index()].clone().unwrap_or_default();
            let (Some(mut x), Some(mut y)) = (g[a.index()].take(), g[b.index()].take()) else { continue };
            for ((x, y), d) in x.iter_mut().zip(y.iter_mut()).zip(&steer) {
                let (s, c) = d.sin_cos();
                (*x, *y) = (*x * c + *y * s, -*x * s + *y * c);
            }
            g[a.index()] = Some(x);
            g[b.index()] = Some(y);
        }
    }
}

/// Where an instant's values are in the file's columns.
#[derive(Clone, Copy)]
enum At {
    Row(usize),
    /// Between rows j and j + 1, at fraction u (linear).
    Between(usize, f64),
}

impl At {
    fn value(self, c: &[f64]) -> f64 {
        match self {
            At::Row(k) => c[k],
            At::Between(j, u) => c[j] + u * (c[j + 1] - c[j]),
        }
    }
}

/// The iterator of [`Series::states`].
pub struct States<'a> {
    series: &'a Series,
    derive: Option<&'a Derivation>,
    k: usize,
    /// The row at or before the current instant.
    segment: usize,
    /// The previous instant's (t, ω, spin angle) per wheel, for the integral.
    last: Option<[(f64, f64, f64); 4]>,
}

impl Iterator for States<'_> {
    type Item = [TireState; 4];

    fn next(&mut self) -> Option<[TireState; 4]> {
        let s = self.series;
        if self.k >= s.len() {
            return None;
        }
        let t_raw = &s.t;
        // The instant, and where its values are: a row, or between two.
        let (t, at) = match s.grid {
            Grid::Rows => (t_raw[self.k], At::Row(self.k)),
            Grid::Resampled { t0, step, .. } => {
                let t = t0 + self.k as f64 * step;
                while self.segment + 2 < t_raw.len() && t_raw[self.segment + 1] <= t {
                    self.segment += 1;
                }
                let j = self.segment;
                (t, At::Between(j, ((t - t_raw[j]) / (t_raw[j + 1] - t_raw[j])).clamp(0.0, 1.0)))
            }
        };
        let j = self.segment.min(t_raw.len() - 2);
        let mut states = [TireState::default(); 4];
        let mut spins = [(t, f64::NAN, f64::NAN); 4];
        for w in Wheel::ALL {
            let k = w.index();
            let g = &s.given[k];
            let mut v = [f64::NAN; 17];
            for f in Field::ALL {
                if let Some(c) = &g[f.index()] {
                    v[f.index()] = at.value(c);
                }
            }
            if let Some(d) = self.derive {
                let kappa = if v[Field::Kappa.index()].is_finite() { v[Field::Kappa.index()] } else { 0.0 };
                let (fz, p) = (v[Field::Fz.index()], &mut v[Field::Pressure.index()]);
                if !p.is_finite() {
                    *p = d.pressure[k];
                }
                let p = *p;
                if !v[Field::Gamma.index()].is_finite() {
                    v[Field::Gamma.index()] = 0.0;
                }
                // ω: given, else the spin angle's slope, else from Vx.
                if !v[Field::Omega.index()].is_finite()
                    && let Some(psi) = &g[Field::SpinAngle.index()]
                {
                    let row = match s.grid {
                        Grid::Rows => self.k.min(t_raw.len() - 2),
                        Grid::Resampled { .. } => j,
                    };
                    v[Field::Omega.index()] = (psi[row + 1] - psi[row]) / (t_raw[row + 1] - t_raw[row]);
                }
                let vx = v[Field::Vx.index()];
                if !v[Field::Re.index()].is_finite() {
                    let omega = v[Field::Omega.index()];
                    let omega = if omega.is_finite() {
                        omega
                    } else {
                        vx * (1.0 + kappa) / d.tires[k].mf.params.unloaded_radius
                    };
                    v[Field::Re.index()] = d.tires[k].mf.effective_rolling_radius(fz, omega, p);
                }
                let re = v[Field::Re.index()];
                if !v[Field::Omega.index()].is_finite() {
                    v[Field::Omega.index()] = vx * (1.0 + kappa) / re;
                }
                if !vx.is_finite() {
                    v[Field::Vx.index()] = v[Field::Omega.index()] * re / (1.0 + kappa);
                }
                if !v[Field::SpinAngle.index()].is_finite() {
                    let omega = v[Field::Omega.index()];
                    v[Field::SpinAngle.index()] = match &self.last {
                        None => 0.0,
                        Some(last) => {
                            let (t_prev, om_prev, psi_prev) = last[k];
                            psi_prev + 0.5 * (om_prev + omega) * (t - t_prev)
                        }
                    };
                }
                if !(v[Field::MuX.index()].is_finite() && v[Field::MuY.index()].is_finite()) {
                    let input = SlipInput {
                        fz,
                        kappa,
                        alpha: v[Field::Alpha.index()],
                        gamma: v[Field::Gamma.index()],
                        vx: v[Field::Vx.index()].abs(),
                        pressure: p,
                        omega: v[Field::Omega.index()],
                    };
                    let mf = d.tires[k].mf.eval(&input, d.tires[k].mirrored);
                    for (f, mu) in [(Field::MuX, mf.mu_x), (Field::MuY, mf.mu_y)] {
                        if !v[f.index()].is_finite() {
                            v[f.index()] = mu;
                        }
                    }
                }
                spins[k] = (t, v[Field::Omega.index()], v[Field::SpinAngle.index()]);
            }
            states[k] = tire_state(t, &v);
        }
        self.last = Some(spins);
        self.k += 1;
        Some(states)
    }
}
