//! Drive cycles and their stop-to-stop segments.
//!
//! A [`DriveCycle`] is a speed trace sampled on a uniform time grid. Three standard
//! cycles are embedded in the library, so they work without any data files:
//!
//! * [`DriveCycle::udds`] — the EPA Urban Dynamometer Driving Schedule (1369 s,
//!   1370 samples at 1 Hz, ≈ 11.99 km);
//! * [`DriveCycle::hwfet`] — the EPA Highway Fuel Economy Test (765 s, 766 samples
//!   at 1 Hz, ≈ 16.51 km);
//! * [`DriveCycle::ftp75`] — the EPA Federal Test Procedure FTP-75, i.e. the UDDS
//!   followed by its first 505 s again (1874 s, 1875 samples, see
//!   [`DriveCycle::ftp75`] for how the phases are joined).
//!
//! Source of the data: US Environmental Protection Agency (EPA), *Dynamometer
//! Drive Schedules* (UDDS and HWFET speed–time traces), a work of the US
//! government in the public domain. The embedded files `data/udds.csv` and
//! `data/hwfet.csv` hold those traces converted to m/s.
//!
//! Other cycles are read from CSV files with the same columns as the embedded
//! ones (see [`DriveCycle::from_csv_str`]).
//!
//! [`DriveCycle::segments`] splits a cycle into its stop-to-stop segments, the raw
//! material of the "typical" baseline of the paper (section 3, see
//! [`crate::typical`]).

use crate::profile::SpeedProfile;
use std::path::Path;

/// Speeds at or below this value (m/s) count as standstill.
pub const STOP_THRESHOLD_MPS: f64 = 1e-9;

/// Relative tolerance on the time step when checking that a CSV is uniformly sampled.
const DT_REL_TOL: f64 = 1e-6;

/// Number of seconds (= 1 Hz samples after the first) of the UDDS that the
/// FTP-75 hot-start phase repeats.
const FTP75_HOT_START_S: usize = 505;

const UDDS_CSV: &str = include_str!("../data/udds.csv");
const HWFET_CSV: &str = include_str!("../data/hwfet.csv");

/// Expected CSV header columns, in order (the third is optional).
const HEADER: [&str; 3] = ["time_seconds", "speed_meters_per_second", "grade"];

/// Errors from loading or validating a drive cycle.
///
/// Line numbers are 1-based lines of the CSV text, the header being line 1.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CycleError {
    /// Neither a built-in cycle name nor a readable file.
    #[error(
        "unknown drive cycle `{spec}`: not a built-in cycle (udds, hwfet, ftp75) \
         and not a readable file ({message})"
    )]
    NotFound {
        /// The argument given to [`DriveCycle::load`].
        spec: String,
        /// The I/O error message.
        message: String,
    },
    /// The text has no data rows.
    #[error("drive cycle {source_name}: no data rows")]
    Empty {
        /// The file or cycle name being read.
        source_name: String,
    },
    /// The header line does not name the expected columns.
    #[error(
        "drive cycle {source_name}: line {line}: unexpected header `{found}` \
         (expected `time_seconds,speed_meters_per_second[,grade]`)"
    )]
    Header {
        /// The file or cycle name being read.
        source_name: String,
        /// 1-based line number.
        line: usize,
        /// The header line as found.
        found: String,
    },
    /// A row has the wrong number of comma-separated fields.
    #[error("drive cycle {source_name}: line {line}: expected {expected} columns, found {found}")]
    ColumnCount {
        /// The file or cycle name being read.
        source_name: String,
        /// 1-based line number.
        line: usize,
        /// Number of columns required (set by the header or the first row).
        expected: usize,
        /// Number of columns found.
        found: usize,
    },
    /// A field is not a number.
    #[error(
        "drive cycle {source_name}: line {line}: column `{column}` is not a number: `{value}`"
    )]
    NotNumeric {
        /// The file or cycle name being read.
        source_name: String,
        /// 1-based line number.
        line: usize,
        /// The column name.
        column: &'static str,
        /// The field text.
        value: String,
    },
    /// A field is NaN or infinite.
    #[error("drive cycle {source_name}: line {line}: column `{column}` is not finite: {value}")]
    NotFinite {
        /// The file or cycle name being read.
        source_name: String,
        /// 1-based line number.
        line: usize,
        /// The column name.
        column: &'static str,
        /// The value parsed.
        value: f64,
    },
    /// A speed is negative.
    #[error("drive cycle {source_name}: line {line}: negative speed {value} m/s")]
    NegativeSpeed {
        /// The file or cycle name being read.
        source_name: String,
        /// 1-based line number.
        line: usize,
        /// The speed found.
        value: f64,
    },
    /// A time stamp is not greater than the previous one.
    #[error(
        "drive cycle {source_name}: line {line}: time {value} s is not greater than \
         the previous time {previous} s"
    )]
    NonIncreasingTime {
        /// The file or cycle name being read.
        source_name: String,
        /// 1-based line number.
        line: usize,
        /// The previous time stamp, s.
        previous: f64,
        /// The offending time stamp, s.
        value: f64,
    },
    /// The time step differs from the first one.
    #[error(
        "drive cycle {source_name}: line {line}: non-uniform time step {found} s \
         (time {value} s; the first step is {expected} s)"
    )]
    NonUniformTime {
        /// The file or cycle name being read.
        source_name: String,
        /// 1-based line number.
        line: usize,
        /// The offending time stamp, s.
        value: f64,
        /// The step set by the first two rows, s.
        expected: f64,
        /// The step ending at this row, s.
        found: f64,
    },
    /// Fewer than two samples: no time step can be inferred.
    #[error("drive cycle {source_name}: {count} data row(s), at least 2 are needed")]
    TooFewSamples {
        /// The file or cycle name being read.
        source_name: String,
        /// Number of data rows found.
        count: usize,
    },
    /// The trace never goes from standstill through motion back to standstill.
    #[error(
        "drive cycle {source_name}: no stop-to-stop segment (the speed must start at 0, \
         rise above 0 and return to 0 at least once)"
    )]
    NoSegments {
        /// The file or cycle name being read.
        source_name: String,
    },
}

/// A speed trace sampled every `dt_s` seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveCycle {
    /// Display name (`"UDDS"`, `"HWFET"`, `"FTP-75"`, or the CSV file stem).
    pub name: String,
    /// Sampling interval, s.
    pub dt_s: f64,
    /// Speeds at `t = k·dt_s`, k = 0, 1, …, m/s (finite, ≥ 0).
    pub speeds_mps: Vec<f64>,
}

/// One stop-to-stop segment of a [`DriveCycle`]: a maximal run of motion together
/// with the standstill sample just before it and the one just after it, so that
/// it starts and ends at rest.
#[derive(Debug, Clone, PartialEq)]
pub struct CycleSegment {
    /// Index in [`DriveCycle::speeds_mps`] of the segment's first (standstill) sample.
    pub start_index: usize,
    /// Speeds of the segment, first and last at standstill, m/s.
    pub speeds_mps: Vec<f64>,
    /// Sampling interval, s (that of the cycle).
    pub dt_s: f64,
    /// Trapezoidal distance, m.
    pub distance_m: f64,
    /// Duration `(len − 1)·dt_s`, s.
    pub duration_s: f64,
}

impl CycleSegment {
    /// Index in [`DriveCycle::speeds_mps`] of the segment's last (standstill) sample.
    pub fn end_index(&self) -> usize {
        self.start_index + self.speeds_mps.len() - 1
    }

    /// Mean speed `distance / duration`, m/s.
    pub fn mean_speed_mps(&self) -> f64 {
        self.distance_m / self.duration_s
    }

    /// The segment as a [`SpeedProfile`] (time origin at the segment start).
    pub fn to_profile(&self) -> SpeedProfile {
        SpeedProfile::new(self.dt_s, self.speeds_mps.clone())
    }
}

impl DriveCycle {
    /// The EPA Urban Dynamometer Driving Schedule (UDDS, "LA-4"): 1370 samples at
    /// 1 Hz (t = 0 … 1369 s), ≈ 11.99 km. Data: US EPA, public domain.
    pub fn udds() -> Self {
        Self::from_csv_str(UDDS_CSV, "UDDS").expect("embedded UDDS data is valid")
    }

    /// The EPA Highway Fuel Economy Test (HWFET): 766 samples at 1 Hz
    /// (t = 0 … 765 s), ≈ 16.51 km. Data: US EPA, public domain.
    pub fn hwfet() -> Self {
        Self::from_csv_str(HWFET_CSV, "HWFET").expect("embedded HWFET data is valid")
    }

    /// The EPA FTP-75 cycle: cold-start phase (UDDS t = 0 … 505 s), stabilized phase
    /// (UDDS t = 505 … 1369 s) and hot-start phase (a repeat of UDDS t = 0 … 505 s).
    /// Data: US EPA UDDS trace, public domain.
    ///
    /// The 10-minute hot soak between the stabilized and hot-start phases is not
    /// driven and is omitted. The UDDS ends at rest (t = 1369 s) and starts at rest
    /// (t = 0), so these two standstill samples are merged into one: the UDDS samples
    /// t = 1 … 505 s are appended after t = 1369 s. The result has 1370 + 505 = 1875
    /// samples (t = 0 … 1874 s), i.e. the EPA's 1874 s driven duration, with no
    /// duplicated sample at the seam, and its last 506 samples (t = 1369 … 1874 s)
    /// equal the UDDS samples t = 0 … 505 s. (Appending t = 0 … 504 s instead would
    /// double the seam standstill and cut the hot-start phase at 0.45 m/s, losing its
    /// final stop.)
    pub fn ftp75() -> Self {
        let udds = Self::udds();
        debug_assert!(udds
            .speeds_mps
            .last()
            .is_some_and(|&v| v <= STOP_THRESHOLD_MPS));
        debug_assert!(udds.speeds_mps[0] <= STOP_THRESHOLD_MPS);
        let mut speeds = udds.speeds_mps.clone();
        speeds.extend_from_slice(&udds.speeds_mps[1..=FTP75_HOT_START_S]);
        DriveCycle {
            name: "FTP-75".to_string(),
            dt_s: udds.dt_s,
            speeds_mps: speeds,
        }
    }

    /// Loads a cycle: `udds`, `hwfet` or `ftp75` (also `ftp-75`; case-insensitive)
    /// select a built-in cycle, anything else is read as a path to a CSV file (see
    /// [`DriveCycle::from_csv_str`]; the cycle is named after the file stem).
    pub fn load(spec: &str) -> Result<Self, CycleError> {
        match spec.to_ascii_lowercase().as_str() {
            "udds" => return Ok(Self::udds()),
            "hwfet" => return Ok(Self::hwfet()),
            "ftp75" | "ftp-75" => return Ok(Self::ftp75()),
            _ => {}
        }
        let path = Path::new(spec);
        let text = std::fs::read_to_string(path).map_err(|e| CycleError::NotFound {
            spec: spec.to_string(),
            message: e.to_string(),
        })?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| spec.to_string());
        let mut cycle = parse_csv(&text, spec)?;
        cycle.name = name;
        Ok(cycle)
    }

    /// Parses a cycle from CSV text; `name` becomes [`DriveCycle::name`] and is used in
    /// error messages.
    ///
    /// Format: an optional header `time_seconds,speed_meters_per_second[,grade]`, then
    /// one row per sample with the time (s), the speed (m/s) and optionally the grade
    /// (parsed and checked for finiteness, then ignored: the paper assumes a flat
    /// road). Times may start anywhere but must be strictly increasing and uniformly
    /// spaced (relative tolerance 1e-6); speeds must be finite and ≥ 0. Blank lines and
    /// lines starting with `#` are skipped. The trace must contain at least one
    /// stop-to-stop segment.
    pub fn from_csv_str(text: &str, name: &str) -> Result<Self, CycleError> {
        parse_csv(text, name)
    }

    /// Duration `(len − 1)·dt_s`, s.
    pub fn duration_s(&self) -> f64 {
        self.speeds_mps.len().saturating_sub(1) as f64 * self.dt_s
    }

    /// Trapezoidal distance, m.
    pub fn distance_m(&self) -> f64 {
        self.to_profile().distance_m()
    }

    /// The whole cycle as a [`SpeedProfile`].
    pub fn to_profile(&self) -> SpeedProfile {
        SpeedProfile::new(self.dt_s, self.speeds_mps.clone())
    }

    /// Stop-to-stop segments, in order.
    ///
    /// Each segment is a maximal run of samples with speed > [`STOP_THRESHOLD_MPS`]
    /// together with the standstill sample before and after it, so that it starts
    /// and ends at rest and consecutive segments share no motion samples (a segment's
    /// last sample is the next one's first when the stop lasts a single sample). A
    /// run of motion at the beginning or end of the trace that is not bounded by
    /// standstill on both sides is dropped.
    pub fn segments(&self) -> Vec<CycleSegment> {
        let v = &self.speeds_mps;
        let mut out = Vec::new();
        let mut last_stop: Option<usize> = None;
        let mut moving = false;
        for (i, &s) in v.iter().enumerate() {
            if s <= STOP_THRESHOLD_MPS {
                if moving {
                    if let Some(start) = last_stop {
                        let speeds = v[start..=i].to_vec();
                        let profile = SpeedProfile::new(self.dt_s, speeds);
                        out.push(CycleSegment {
                            start_index: start,
                            dt_s: self.dt_s,
                            distance_m: profile.distance_m(),
                            duration_s: profile.duration_s(),
                            speeds_mps: profile.speeds_mps,
                        });
                    }
                }
                last_stop = Some(i);
                moving = false;
            } else {
                moving = true;
            }
        }
        out
    }
}

/// One parsed data row.
struct Row {
    line: usize,
    time: f64,
    speed: f64,
}

fn parse_field(
    field: &str,
    column: &'static str,
    line: usize,
    source_name: &str,
) -> Result<f64, CycleError> {
    let value: f64 = field.parse().map_err(|_| CycleError::NotNumeric {
        source_name: source_name.to_string(),
        line,
        column,
        value: field.to_string(),
    })?;
    if !value.is_finite() {
        return Err(CycleError::NotFinite {
            source_name: source_name.to_string(),
            line,
            column,
            value,
        });
    }
    Ok(value)
}

fn parse_csv(text: &str, source_name: &str) -> Result<DriveCycle, CycleError> {
    let err_name = || source_name.to_string();
    let mut expected_cols: Option<usize> = None;
    let mut first_content_line = true;
    let mut rows: Vec<Row> = Vec::new();

    for (idx, raw) in text.lines().enumerate() {
        let line = idx + 1;
        let trimmed = raw.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = trimmed.split(',').map(str::trim).collect();

        if first_content_line {
            first_content_line = false;
            if fields[0].parse::<f64>().is_err() {
                // Header line.
                let ok = (2..=3).contains(&fields.len())
                    && fields
                        .iter()
                        .zip(HEADER.iter())
                        .all(|(f, h)| f.eq_ignore_ascii_case(h));
                if !ok {
                    return Err(CycleError::Header {
                        source_name: err_name(),
                        line,
                        found: trimmed.to_string(),
                    });
                }
                expected_cols = Some(fields.len());
                continue;
            }
            if !(2..=3).contains(&fields.len()) {
                return Err(CycleError::ColumnCount {
                    source_name: err_name(),
                    line,
                    expected: if fields.len() < 2 { 2 } else { 3 },
                    found: fields.len(),
                });
            }
            expected_cols = Some(fields.len());
        }

        let expected = expected_cols.expect("set by the first content line");
        if fields.len() != expected {
            return Err(CycleError::ColumnCount {
                source_name: err_name(),
                line,
                expected,
                found: fields.len(),
            });
        }
        let time = parse_field(fields[0], HEADER[0], line, source_name)?;
        let speed = parse_field(fields[1], HEADER[1], line, source_name)?;
        if expected == 3 {
            parse_field(fields[2], HEADER[2], line, source_name)?;
        }
        if speed < 0.0 {
            return Err(CycleError::NegativeSpeed {
                source_name: err_name(),
                line,
                value: speed,
            });
        }

        if let Some(prev) = rows.last() {
            if time <= prev.time {
                return Err(CycleError::NonIncreasingTime {
                    source_name: err_name(),
                    line,
                    previous: prev.time,
                    value: time,
                });
            }
            if rows.len() >= 2 {
                let expected_dt = rows[1].time - rows[0].time;
                let found = time - prev.time;
                if (found - expected_dt).abs() > DT_REL_TOL * expected_dt {
                    return Err(CycleError::NonUniformTime {
                        source_name: err_name(),
                        line,
                        value: time,
                        expected: expected_dt,
                        found,
                    });
                }
            }
        }
        rows.push(Row { line, time, speed });
    }

    match rows.len() {
        0 => {
            return Err(CycleError::Empty {
                source_name: err_name(),
            })
        }
        1 => {
            return Err(CycleError::TooFewSamples {
                source_name: err_name(),
                count: 1,
            })
        }
        _ => {}
    }
    debug_assert!(rows.windows(2).all(|w| w[0].line < w[1].line));

    let n = rows.len();
    let dt_s = (rows[n - 1].time - rows[0].time) / (n - 1) as f64;
    let cycle = DriveCycle {
        name: source_name.to_string(),
        dt_s,
        speeds_mps: rows.iter().map(|r| r.speed).collect(),
    };
    if cycle.segments().is_empty() {
        return Err(CycleError::NoSegments {
            source_name: err_name(),
        });
    }
    Ok(cycle)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel_err(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn udds_length_and_distance() {
        let c = DriveCycle::udds();
        assert_eq!(c.name, "UDDS");
        assert_eq!(c.speeds_mps.len(), 1370);
        assert_eq!(c.dt_s, 1.0);
        assert_eq!(c.duration_s(), 1369.0);
        // The data's trapezoidal distance is 11 990.4 m (EPA: 7.45 mi ≈ 11.99 km).
        assert!(
            rel_err(c.distance_m(), 11_990.4) < 1e-4,
            "{}",
            c.distance_m()
        );
        assert!(rel_err(c.distance_m(), 11_990.0) < 0.005);
    }

    #[test]
    fn hwfet_length_and_distance() {
        let c = DriveCycle::hwfet();
        assert_eq!(c.speeds_mps.len(), 766);
        assert_eq!(c.dt_s, 1.0);
        // EPA: 10.26 mi ≈ 16.51 km.
        assert!(
            rel_err(c.distance_m(), 16_510.0) < 0.005,
            "{}",
            c.distance_m()
        );
        let segs = c.segments();
        assert_eq!(segs.len(), 1, "the HWFET is a single stop-to-stop run");
        assert!(rel_err(segs[0].distance_m, c.distance_m()) < 1e-12);
    }

    #[test]
    fn ftp75_length_and_hot_start_tail() {
        let udds = DriveCycle::udds();
        let ftp = DriveCycle::ftp75();
        assert_eq!(ftp.name, "FTP-75");
        assert_eq!(ftp.speeds_mps.len(), 1875);
        assert_eq!(ftp.duration_s(), 1874.0);
        assert_eq!(&ftp.speeds_mps[..1370], &udds.speeds_mps[..]);
        // The last 505 s (506 samples, t = 1369 … 1874) repeat UDDS t = 0 … 505.
        assert_eq!(&ftp.speeds_mps[1369..], &udds.speeds_mps[..=505]);
        assert_eq!(*ftp.speeds_mps.last().unwrap(), 0.0);
        // Distance: UDDS + its first 505 s (EPA cold-start phase: 3.59 mi ≈ 5.78 km),
        // i.e. the EPA FTP-75 total of 11.04 mi ≈ 17.77 km.
        let head = SpeedProfile::new(1.0, udds.speeds_mps[..=505].to_vec()).distance_m();
        assert!(rel_err(ftp.distance_m(), udds.distance_m() + head) < 1e-12);
        assert!(rel_err(head, 5_779.3) < 1e-4, "{head}");
        assert!(
            rel_err(ftp.distance_m(), 17_770.0) < 0.005,
            "{}",
            ftp.distance_m()
        );
    }

    #[test]
    fn udds_segments() {
        let c = DriveCycle::udds();
        let segs = c.segments();
        assert_eq!(segs.len(), 17);
        let mut prev_end = 0;
        for s in &segs {
            assert_eq!(s.speeds_mps[0], 0.0);
            assert_eq!(*s.speeds_mps.last().unwrap(), 0.0);
            assert!(s.speeds_mps[1..s.speeds_mps.len() - 1]
                .iter()
                .all(|&v| v > STOP_THRESHOLD_MPS));
            assert!(s.distance_m > 0.0);
            assert!(s.duration_s > 0.0);
            assert!(s.start_index >= prev_end);
            assert_eq!(
                &c.speeds_mps[s.start_index..=s.end_index()],
                &s.speeds_mps[..]
            );
            prev_end = s.end_index();
        }
        let total: f64 = segs.iter().map(|s| s.distance_m).sum();
        assert!(rel_err(total, c.distance_m()) < 1e-12);
    }

    #[test]
    fn ftp75_segments() {
        let udds = DriveCycle::udds().segments();
        let ftp = DriveCycle::ftp75().segments();
        let hot: Vec<_> = udds.iter().filter(|s| s.end_index() <= 505).collect();
        assert_eq!(hot.len(), 5);
        assert_eq!(ftp.len(), udds.len() + hot.len());
        assert_eq!(ftp.len(), 22);
        for (s, h) in ftp[udds.len()..].iter().zip(&hot) {
            assert_eq!(s.start_index, h.start_index + 1369);
            assert_eq!(s.speeds_mps, h.speeds_mps);
        }
    }

    #[test]
    fn segments_drop_open_runs_and_share_single_stops() {
        let c = DriveCycle {
            name: "t".into(),
            dt_s: 0.5,
            speeds_mps: vec![1.0, 0.0, 2.0, 0.0, 3.0, 3.0, 0.0, 0.0, 4.0],
        };
        let segs = c.segments();
        assert_eq!(segs.len(), 2);
        assert_eq!(segs[0].start_index, 1);
        assert_eq!(segs[0].speeds_mps, vec![0.0, 2.0, 0.0]);
        assert_eq!(segs[0].distance_m, 1.0);
        assert_eq!(segs[0].duration_s, 1.0);
        assert_eq!(segs[1].start_index, 3);
        assert_eq!(segs[1].speeds_mps, vec![0.0, 3.0, 3.0, 0.0]);
        assert_eq!(segs[1].distance_m, 3.0);
        assert_eq!(segs[1].end_index(), 6);
    }

    #[test]
    fn csv_parses_with_and_without_grade_and_offset_time() {
        let text = "time_seconds,speed_meters_per_second,grade\n\
                    10,0,0\n10.5,1,0.01\n11,2,0\n11.5,0,0\n";
        let c = DriveCycle::from_csv_str(text, "mine").unwrap();
        assert_eq!(c.name, "mine");
        assert_eq!(c.dt_s, 0.5);
        assert_eq!(c.speeds_mps, vec![0.0, 1.0, 2.0, 0.0]);

        let text =
            "# comment\r\ntime_seconds,speed_meters_per_second\r\n\r\n0,0\r\n0.1,1\r\n0.2,0\r\n";
        let c = DriveCycle::from_csv_str(text, "crlf").unwrap();
        assert!((c.dt_s - 0.1).abs() < 1e-12);
        assert_eq!(c.speeds_mps.len(), 3);

        let c = DriveCycle::from_csv_str("0,0\n1,3\n2,0\n", "noheader").unwrap();
        assert_eq!(c.speeds_mps, vec![0.0, 3.0, 0.0]);
    }

    fn err(text: &str) -> CycleError {
        DriveCycle::from_csv_str(text, "bad.csv").unwrap_err()
    }

    const H: &str = "time_seconds,speed_meters_per_second,grade\n";

    #[test]
    fn csv_errors_name_line_and_value() {
        let e = err(&format!("{H}0,0,0\n1,abc,0\n2,0,0\n"));
        assert!(
            matches!(
                e,
                CycleError::NotNumeric {
                    line: 3,
                    column: "speed_meters_per_second",
                    ..
                }
            ),
            "{e:?}"
        );
        let m = e.to_string();
        assert!(
            m.contains("bad.csv") && m.contains("line 3") && m.contains("`abc`"),
            "{m}"
        );

        let e = err(&format!("{H}0,0,0\n1,NaN,0\n2,0,0\n"));
        assert!(matches!(e, CycleError::NotFinite { line: 3, .. }), "{e:?}");
        assert!(e.to_string().contains("NaN"));

        let e = err(&format!("{H}0,0,0\n1,2,0\n2,-1.5,0\n3,0,0\n"));
        assert!(matches!(e, CycleError::NegativeSpeed { line: 4, value, .. } if value == -1.5));
        assert!(e.to_string().contains("line 4") && e.to_string().contains("-1.5"));

        let e = err(&format!("{H}0,0,0\n1,2,0\n1,1,0\n"));
        assert!(
            matches!(e, CycleError::NonIncreasingTime { line: 4, .. }),
            "{e:?}"
        );
        let e = err(&format!("{H}0,0,0\n1,2,0\n0.5,1,0\n"));
        assert!(
            matches!(e, CycleError::NonIncreasingTime { line: 4, .. }),
            "{e:?}"
        );

        let e = err(&format!("{H}0,0,0\n1,2,0\n2,2,0\n4,0,0\n"));
        assert!(matches!(e, CycleError::NonUniformTime { line: 5, value, .. } if value == 4.0));
        assert!(e.to_string().contains("line 5"));

        let e = err(&format!("{H}0,0,0\n1,2\n2,0,0\n"));
        assert!(
            matches!(
                e,
                CycleError::ColumnCount {
                    line: 3,
                    expected: 3,
                    found: 2,
                    ..
                }
            ),
            "{e:?}"
        );
        let e = err("time_seconds,speed_meters_per_second\n0,0\n1,2,0\n");
        assert!(
            matches!(
                e,
                CycleError::ColumnCount {
                    line: 3,
                    expected: 2,
                    found: 3,
                    ..
                }
            ),
            "{e:?}"
        );

        let e = err(&format!("{H}0,0,0\n1,2,x\n2,0,0\n"));
        assert!(
            matches!(
                e,
                CycleError::NotNumeric {
                    line: 3,
                    column: "grade",
                    ..
                }
            ),
            "{e:?}"
        );

        let e = err("time,speed\n0,0\n");
        assert!(matches!(e, CycleError::Header { line: 1, .. }), "{e:?}");
        assert!(e.to_string().contains("time,speed"));

        assert!(matches!(err(H), CycleError::Empty { .. }));
        assert!(matches!(err(""), CycleError::Empty { .. }));
        assert!(matches!(
            err(&format!("{H}0,0,0\n")),
            CycleError::TooFewSamples { count: 1, .. }
        ));

        let e = err(&format!("{H}0,1,0\n1,2,0\n2,0,0\n3,0,0\n"));
        assert!(matches!(e, CycleError::NoSegments { .. }), "{e:?}");
        assert!(matches!(
            err(&format!("{H}0,0,0\n1,0,0\n")),
            CycleError::NoSegments { .. }
        ));
    }

    #[test]
    fn load_builtins_and_files() {
        assert_eq!(DriveCycle::load("udds").unwrap(), DriveCycle::udds());
        assert_eq!(DriveCycle::load("HWFET").unwrap(), DriveCycle::hwfet());
        assert_eq!(DriveCycle::load("ftp75").unwrap(), DriveCycle::ftp75());
        assert_eq!(DriveCycle::load("FTP-75").unwrap(), DriveCycle::ftp75());

        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("short.csv");
        std::fs::write(&path, format!("{H}0,0,0\n1,5,0\n2,0,0\n")).unwrap();
        let c = DriveCycle::load(path.to_str().unwrap()).unwrap();
        assert_eq!(c.name, "short");
        assert_eq!(c.speeds_mps, vec![0.0, 5.0, 0.0]);

        let bad = dir.path().join("bad.csv");
        std::fs::write(&bad, format!("{H}0,0,0\n1,-5,0\n2,0,0\n")).unwrap();
        let m = DriveCycle::load(bad.to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(m.contains("bad.csv") && m.contains("line 3"), "{m}");

        let e = DriveCycle::load("no/such/cycle.csv").unwrap_err();
        assert!(matches!(e, CycleError::NotFound { .. }));
        assert!(e.to_string().contains("no/such/cycle.csv"));
    }
}
