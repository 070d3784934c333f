//! Measured efficiency maps on a rectangular `(speed, torque)` grid, read from CSV and
//! interpolated with C¹ bicubic Hermite patches.
//!
//! At every node the interpolant takes the measured value `f`, the slopes `f_ω` and
//! `f_T` (PCHIP slopes of the grid line through the node along each axis) and the
//! twist `f_ωT` (the mean of the PCHIP slopes of `f_ω` along `T` and of `f_T` along
//! `ω`). Each cell is the tensor-product cubic Hermite patch of its four corners;
//! neighbouring cells share the value and both slopes along their common edge, so the
//! surface is C¹.
//!
//! A grid whose torques are all `≥ 0` is taken to describe both power-flow directions
//! and is evaluated at `|T|`; when it starts exactly at `T = 0` its torque slope on
//! that row is set to zero, so the mirrored surface stays C¹.

use super::spline::{hermite_basis, interval, pchip_slopes};
use super::MapError;
use std::collections::HashMap;

/// Column names of the CSV header, in order.
pub(crate) const CSV_COLUMNS: [&str; 3] = ["speed_rpm", "torque_nm", "efficiency"];

/// A bicubic Hermite surface over a rectangular grid.
#[derive(Debug, Clone)]
pub(crate) struct GridMap {
    /// Speed nodes, rad/s, strictly increasing.
    omega: Vec<f64>,
    /// Torque nodes, N·m, strictly increasing.
    torque: Vec<f64>,
    /// Node data `[f, f_ω, f_T, f_ωT]`, index `i·n_torque + j`.
    node: Vec<[f64; 4]>,
    /// Evaluate at `|T|` (the grid holds motoring torques only).
    mirror: bool,
}

impl GridMap {
    /// Builds the surface from node values `eta[i][j]` at `omega[i]`, `torque[j]`.
    fn new(omega: Vec<f64>, torque: Vec<f64>, eta: &[Vec<f64>]) -> Self {
        let (ni, nj) = (omega.len(), torque.len());
        let mirror = torque[0] >= 0.0;
        let mut fx = vec![vec![0.0; nj]; ni];
        let mut fy = vec![vec![0.0; nj]; ni];
        for j in 0..nj {
            let col: Vec<f64> = (0..ni).map(|i| eta[i][j]).collect();
            for (i, d) in pchip_slopes(&omega, &col).into_iter().enumerate() {
                fx[i][j] = d;
            }
        }
        for i in 0..ni {
            fy[i] = pchip_slopes(&torque, &eta[i]);
        }
        if mirror && torque[0] == 0.0 {
            for row in fy.iter_mut() {
                row[0] = 0.0;
            }
        }
        let mut node = vec![[0.0; 4]; ni * nj];
        for i in 0..ni {
            let fxy_t = pchip_slopes(&torque, &fx[i]);
            for j in 0..nj {
                node[i * nj + j] = [eta[i][j], fx[i][j], fy[i][j], fxy_t[j]];
            }
        }
        for j in 0..nj {
            let col: Vec<f64> = (0..ni).map(|i| fy[i][j]).collect();
            for (i, d) in pchip_slopes(&omega, &col).into_iter().enumerate() {
                let n = &mut node[i * nj + j];
                n[3] = 0.5 * (n[3] + d);
            }
        }
        if mirror && torque[0] == 0.0 {
            for i in 0..ni {
                node[i * nj][3] = 0.0;
            }
        }
        Self {
            omega,
            torque,
            node,
            mirror,
        }
    }

    /// Value and gradient `(η, ∂η/∂ω, ∂η/∂T)` at a point already clamped to the motor
    /// domain; points outside the grid's own range are clamped to it with a zero slope
    /// along the clamped axis.
    pub(crate) fn eval(&self, omega: f64, torque: f64) -> (f64, f64, f64) {
        let (tq, sign) = if self.mirror {
            (torque.abs(), if torque < 0.0 { -1.0 } else { 1.0 })
        } else {
            (torque, 1.0)
        };
        let (x, x_in) = clamp_to(omega, &self.omega);
        let (y, y_in) = clamp_to(tq, &self.torque);
        let i = interval(&self.omega, x);
        let j = interval(&self.torque, y);
        let (wx, dwx) = hermite_basis(x, self.omega[i], self.omega[i + 1]);
        let (wy, dwy) = hermite_basis(y, self.torque[j], self.torque[j + 1]);
        let nj = self.torque.len();
        let (mut f, mut fx, mut fy) = (0.0, 0.0, 0.0);
        // Basis slots: 0 = value at the low node, 1 = slope at the low node,
        // 2 = value at the high node, 3 = slope at the high node.
        for a in 0..4 {
            let (ii, x_slope) = (i + a / 2, a % 2 == 1);
            for b in 0..4 {
                let (jj, y_slope) = (j + b / 2, b % 2 == 1);
                let n = &self.node[ii * nj + jj];
                let c = match (x_slope, y_slope) {
                    (false, false) => n[0],
                    (true, false) => n[1],
                    (false, true) => n[2],
                    (true, true) => n[3],
                };
                f += wx[a] * wy[b] * c;
                fx += dwx[a] * wy[b] * c;
                fy += wx[a] * dwy[b] * c;
            }
        }
        let fx = if x_in { fx } else { 0.0 };
        let fy = if y_in { sign * fy } else { 0.0 };
        (f, fx, fy)
    }
}

/// Clamps `v` into `[nodes[0], nodes[last]]`; `true` when it was inside.
fn clamp_to(v: f64, nodes: &[f64]) -> (f64, bool) {
    let (lo, hi) = (nodes[0], nodes[nodes.len() - 1]);
    if v < lo {
        (lo, false)
    } else if v > hi {
        (hi, false)
    } else {
        (v, true)
    }
}

/// One parsed data row.
struct Row {
    line: usize,
    speed_rpm: f64,
    torque_nm: f64,
    eta: f64,
}

fn parse_field(text: &str, line: usize, column: &'static str) -> Result<f64, MapError> {
    let bad = |reason: &'static str| MapError::CsvValue {
        row: line,
        column,
        text: text.to_string(),
        reason,
    };
    let v: f64 = text.parse().map_err(|_| bad("not a number"))?;
    if !v.is_finite() {
        return Err(bad("must be finite"));
    }
    Ok(v)
}

/// Parses CSV text `speed_rpm,torque_nm,efficiency` into a grid surface.
///
/// Blank lines and lines starting with `#` are skipped; the first other line is the
/// header. Row numbers in errors are 1-based line numbers of the text.
pub(crate) fn parse_csv(text: &str) -> Result<GridMap, MapError> {
    let mut header_seen = false;
    let mut rows: Vec<Row> = Vec::new();
    let mut seen: HashMap<(u64, u64), usize> = HashMap::new();
    let mut last_line = 0;
    for (idx, raw) in text.lines().enumerate() {
        let line = idx + 1;
        last_line = line;
        let s = raw.trim();
        if s.is_empty() || s.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = s.split(',').map(str::trim).collect();
        if fields.len() != 3 {
            return Err(MapError::CsvColumns {
                row: line,
                found: fields.len(),
            });
        }
        if !header_seen {
            let ok = fields
                .iter()
                .zip(CSV_COLUMNS)
                .all(|(f, c)| f.eq_ignore_ascii_case(c));
            if !ok {
                return Err(MapError::CsvHeader {
                    row: line,
                    found: s.to_string(),
                });
            }
            header_seen = true;
            continue;
        }
        let speed_rpm = parse_field(fields[0], line, CSV_COLUMNS[0])?;
        let torque_nm = parse_field(fields[1], line, CSV_COLUMNS[1])?;
        let eta = parse_field(fields[2], line, CSV_COLUMNS[2])?;
        if speed_rpm < 0.0 {
            return Err(MapError::CsvValue {
                row: line,
                column: CSV_COLUMNS[0],
                text: fields[0].to_string(),
                reason: "must be >= 0",
            });
        }
        if !(eta > 0.0 && eta <= 1.0) {
            return Err(MapError::CsvValue {
                row: line,
                column: CSV_COLUMNS[2],
                text: fields[2].to_string(),
                reason: "must be in (0, 1]",
            });
        }
        // `+ 0.0` folds −0 into +0 so that both spell the same grid line.
        let key = ((speed_rpm + 0.0).to_bits(), (torque_nm + 0.0).to_bits());
        if let Some(&first_row) = seen.get(&key) {
            return Err(MapError::CsvDuplicate {
                row: line,
                first_row,
                speed_rpm,
                torque_nm,
            });
        }
        seen.insert(key, line);
        rows.push(Row {
            line,
            speed_rpm: speed_rpm + 0.0,
            torque_nm: torque_nm + 0.0,
            eta,
        });
    }
    if !header_seen {
        return Err(MapError::CsvHeader {
            row: last_line.max(1),
            found: String::new(),
        });
    }
    let axis = |get: fn(&Row) -> f64| {
        let mut v: Vec<f64> = rows.iter().map(get).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    let speeds = axis(|r| r.speed_rpm);
    let torques = axis(|r| r.torque_nm);
    for (name, n) in [
        (CSV_COLUMNS[0], speeds.len()),
        (CSV_COLUMNS[1], torques.len()),
    ] {
        if n < 2 {
            return Err(MapError::CsvAxis {
                axis: name,
                count: n,
            });
        }
    }
    let (ni, nj) = (speeds.len(), torques.len());
    let index = |axis: &[f64], v: f64| axis.binary_search_by(|a| a.total_cmp(&v)).unwrap_or(0);
    let mut eta = vec![vec![f64::NAN; nj]; ni];
    // Per value: how many rows use it and the first row that does.
    let mut speed_use = vec![(0usize, usize::MAX); ni];
    let mut torque_use = vec![(0usize, usize::MAX); nj];
    for r in &rows {
        let (i, j) = (index(&speeds, r.speed_rpm), index(&torques, r.torque_nm));
        eta[i][j] = r.eta;
        speed_use[i].0 += 1;
        speed_use[i].1 = speed_use[i].1.min(r.line);
        torque_use[j].0 += 1;
        torque_use[j].1 = torque_use[j].1.min(r.line);
    }
    for i in 0..ni {
        for j in 0..nj {
            if eta[i][j].is_nan() {
                // Blame the rarer of the two values: a torque used at few speeds is the
                // odd row out; otherwise the speed's own rows lack the torque.
                let speed_share = speed_use[i].0 as f64 / nj as f64;
                let torque_share = torque_use[j].0 as f64 / ni as f64;
                let row = if torque_share < speed_share {
                    torque_use[j].1
                } else {
                    speed_use[i].1
                };
                return Err(MapError::CsvMissingPoint {
                    row,
                    speed_rpm: speeds[i],
                    torque_nm: torques[j],
                });
            }
        }
    }
    let omega: Vec<f64> = speeds
        .iter()
        .map(|rpm| rpm * std::f64::consts::PI / 30.0)
        .collect();
    Ok(GridMap::new(omega, torques, &eta))
}
