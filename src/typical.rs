//! The "typical traffic" baseline speed profile (paper, section 3, first paragraph).
//!
//! The paper characterizes a stop-to-stop trip by its distance `X` and average speed
//! `v_avg`, and compares the energy-optimal profile with a *typical* one built from
//! the FTP-75 drive cycle: "the drive cycle was split into segments (stop-to-stop)
//! which is within ±20 % of X, normalized in time and speed and then averaged over
//! all segments", which keeps the accelerations close to those of urban traffic.
//!
//! [`TypicalProfile::build`] implements this as follows:
//!
//! 1. **Select.** Split the cycle into stop-to-stop segments
//!    ([`DriveCycle::segments`]) and keep those whose distance `d` satisfies
//!    `|d − X| ≤ tolerance·X` ([`TypicalOptions::tolerance`], 0.2 by default). If
//!    none qualifies, fall back to the [`TypicalOptions::fallback_count`] segments
//!    nearest to `X` in `|ln(d/X)|` and set [`TypicalProfile::used_fallback`].
//! 2. **Normalize.** Map each kept segment of duration `T` onto `τ = t/T ∈ [0, 1]`
//!    and divide its speed by its mean speed `d/T`, so the shape has mean 1 over `τ`.
//! 3. **Average.** Resample every shape on a common grid of
//!    [`TypicalOptions::resolution`] intervals in `τ` by linear interpolation and
//!    average pointwise. Pin both ends to 0 and divide by the trapezoidal mean, so the
//!    average shape `s(τ)` starts and ends at rest and has mean exactly 1.
//! 4. **Scale.** With `t_f = X / v_avg`, sample `v(t) = v_avg·s(t/t_f)` at the `N + 1`
//!    nodes `t_n = n·t_f/N` (so `v_0 = v_N = 0`), then multiply all speeds by the one
//!    factor that makes the trapezoidal distance ([`SpeedProfile::distance_m`])
//!    equal `X`. The profile therefore covers exactly `X` in `t_f`, at mean speed
//!    exactly `v_avg`, on the same grid as the optimizer's profiles.

use crate::cycle::DriveCycle;
use crate::profile::SpeedProfile;

/// Errors from building a typical profile.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TypicalError {
    /// A trip parameter or option is out of range.
    #[error("typical profile: `{field}` = {value} is invalid: {reason}")]
    InvalidInput {
        /// The offending parameter (`distance_m`, `avg_speed_mps`, `tolerance`, …).
        field: &'static str,
        /// The value given.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// A count is out of range (`n_steps`, `fallback_count`, `resolution`).
    #[error("typical profile: `{field}` = {value} is invalid: {reason}")]
    InvalidCount {
        /// The offending parameter.
        field: &'static str,
        /// The value given.
        value: usize,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// The drive cycle has no stop-to-stop segment.
    #[error("typical profile: drive cycle `{cycle}` has no stop-to-stop segment")]
    NoSegments {
        /// The cycle's name.
        cycle: String,
    },
    /// The averaged shape has no positive area on the requested grid (cannot happen
    /// for cycles whose segments move between their end stops).
    #[error("typical profile: the averaged shape of cycle `{cycle}` covers no distance")]
    Degenerate {
        /// The cycle's name.
        cycle: String,
    },
}

/// Tuning of [`TypicalProfile::build_with`].
#[derive(Debug, Clone, PartialEq)]
pub struct TypicalOptions {
    /// Relative distance window: segments with `|d − X| ≤ tolerance·X` are kept
    /// (paper: ±20 %, i.e. 0.2). Finite, ≥ 0.
    pub tolerance: f64,
    /// Number of segments nearest to `X` (in `|ln(d/X)|`) used when none lies in the
    /// window. ≥ 1.
    pub fallback_count: usize,
    /// Number of intervals of the common normalized-time grid `τ ∈ [0, 1]` on which
    /// the shapes are averaged. ≥ 2.
    pub resolution: usize,
}

impl Default for TypicalOptions {
    fn default() -> Self {
        Self {
            tolerance: 0.2,
            fallback_count: 3,
            resolution: 1000,
        }
    }
}

/// A typical-traffic baseline profile for one stop-to-stop trip.
#[derive(Debug, Clone, PartialEq)]
pub struct TypicalProfile {
    /// The speed profile: `N` steps of `Δt = X / (v_avg·N)`, `v_0 = v_N = 0`, trapezoidal
    /// distance `X` (to rounding), mean speed `v_avg`.
    pub profile: SpeedProfile,
    /// Indices into [`DriveCycle::segments`] of the segments that were averaged, in
    /// cycle order (in order of closeness to `X` when `used_fallback`).
    pub segments_used: Vec<usize>,
    /// Distances of those segments, m (same order as `segments_used`).
    pub segment_distances_m: Vec<f64>,
    /// `true` when no segment was within the tolerance window and the nearest
    /// [`TypicalOptions::fallback_count`] segments were used instead.
    pub used_fallback: bool,
    /// Name of the drive cycle the profile was built from.
    pub cycle_name: String,
}

impl TypicalProfile {
    /// Builds the typical profile for a trip of `distance_m` at mean speed
    /// `avg_speed_mps` on `n_steps` time steps, with the default [`TypicalOptions`]
    /// (±20 % window, as in the paper).
    pub fn build(
        cycle: &DriveCycle,
        distance_m: f64,
        avg_speed_mps: f64,
        n_steps: usize,
    ) -> Result<TypicalProfile, TypicalError> {
        Self::build_with(
            cycle,
            distance_m,
            avg_speed_mps,
            n_steps,
            &TypicalOptions::default(),
        )
    }

    /// As [`TypicalProfile::build`], with explicit options.
    pub fn build_with(
        cycle: &DriveCycle,
        distance_m: f64,
        avg_speed_mps: f64,
        n_steps: usize,
        options: &TypicalOptions,
    ) -> Result<TypicalProfile, TypicalError> {
        validate(distance_m, avg_speed_mps, n_steps, options)?;

        let segments = cycle.segments();
        if segments.is_empty() {
            return Err(TypicalError::NoSegments {
                cycle: cycle.name.clone(),
            });
        }

        // 1. Select.
        let x = distance_m;
        let mut used: Vec<usize> = (0..segments.len())
            .filter(|&i| (segments[i].distance_m - x).abs() <= options.tolerance * x)
            .collect();
        let used_fallback = used.is_empty();
        if used_fallback {
            let closeness = |i: usize| (segments[i].distance_m / x).ln().abs();
            let mut order: Vec<usize> = (0..segments.len()).collect();
            order.sort_by(|&a, &b| closeness(a).total_cmp(&closeness(b)));
            order.truncate(options.fallback_count);
            used = order;
        }

        // 2.–3. Normalize, resample on the common τ grid, average.
        let r = options.resolution;
        let mut shape = vec![0.0; r + 1];
        for &i in &used {
            let seg = &segments[i];
            let mean = seg.mean_speed_mps();
            let p = seg.to_profile();
            for (j, s) in shape.iter_mut().enumerate() {
                let t = seg.duration_s * j as f64 / r as f64;
                *s += p.speed_at(t) / mean;
            }
        }
        let k = used.len() as f64;
        shape.iter_mut().for_each(|s| *s /= k);
        shape[0] = 0.0;
        shape[r] = 0.0;
        let shape_mean: f64 = shape.windows(2).map(|w| 0.5 * (w[0] + w[1])).sum::<f64>() / r as f64;
        if !(shape_mean.is_finite() && shape_mean > 0.0) {
            return Err(TypicalError::Degenerate {
                cycle: cycle.name.clone(),
            });
        }
        shape.iter_mut().for_each(|s| *s /= shape_mean);
        let shape = SpeedProfile::new(1.0 / r as f64, shape);

        // 4. Scale to the request and fix the trapezoidal distance to X.
        let t_f = x / avg_speed_mps;
        let dt = t_f / n_steps as f64;
        let mut speeds: Vec<f64> = (0..=n_steps)
            .map(|n| avg_speed_mps * shape.speed_at(n as f64 / n_steps as f64))
            .collect();
        speeds[0] = 0.0;
        speeds[n_steps] = 0.0;
        let mut profile = SpeedProfile::new(dt, speeds);
        let d = profile.distance_m();
        if !(d.is_finite() && d > 0.0) {
            return Err(TypicalError::Degenerate {
                cycle: cycle.name.clone(),
            });
        }
        let factor = x / d;
        profile.speeds_mps.iter_mut().for_each(|v| *v *= factor);

        Ok(TypicalProfile {
            profile,
            segment_distances_m: used.iter().map(|&i| segments[i].distance_m).collect(),
            segments_used: used,
            used_fallback,
            cycle_name: cycle.name.clone(),
        })
    }
}

fn validate(
    distance_m: f64,
    avg_speed_mps: f64,
    n_steps: usize,
    options: &TypicalOptions,
) -> Result<(), TypicalError> {
    let positive = |field, value: f64| {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(TypicalError::InvalidInput {
                field,
                value,
                reason: "must be finite and > 0",
            })
        }
    };
    positive("distance_m", distance_m)?;
    positive("avg_speed_mps", avg_speed_mps)?;
    if !(options.tolerance.is_finite() && options.tolerance >= 0.0) {
        return Err(TypicalError::InvalidInput {
            field: "tolerance",
            value: options.tolerance,
            reason: "must be finite and ≥ 0",
        });
    }
    let at_least = |field, value: usize, min: usize, reason| {
        if value >= min {
            Ok(())
        } else {
            Err(TypicalError::InvalidCount {
                field,
                value,
                reason,
            })
        }
    };
    at_least(
        "n_steps",
        n_steps,
        2,
        "must be ≥ 2 (the profile starts and ends at rest)",
    )?;
    at_least("fallback_count", options.fallback_count, 1, "must be ≥ 1")?;
    at_least("resolution", options.resolution, 2, "must be ≥ 2")?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::sync::OnceLock;

    fn ftp75() -> &'static DriveCycle {
        static C: OnceLock<DriveCycle> = OnceLock::new();
        C.get_or_init(DriveCycle::ftp75)
    }

    fn udds() -> &'static DriveCycle {
        static C: OnceLock<DriveCycle> = OnceLock::new();
        C.get_or_init(DriveCycle::udds)
    }

    fn check_request(t: &TypicalProfile, x: f64, v_avg: f64, n: usize) {
        let p = &t.profile;
        assert_eq!(p.steps(), n);
        assert_eq!(p.speeds_mps[0], 0.0);
        assert_eq!(p.speeds_mps[n], 0.0);
        assert!(p.speeds_mps.iter().all(|v| v.is_finite() && *v >= 0.0));
        assert!(((p.duration_s() - x / v_avg) / (x / v_avg)).abs() < 1e-12);
        assert!(
            ((p.distance_m() - x) / x).abs() < 1e-9,
            "{} vs {x}",
            p.distance_m()
        );
        assert!(((p.mean_speed_mps() - v_avg) / v_avg).abs() < 1e-9);
        assert_eq!(t.segments_used.len(), t.segment_distances_m.len());
        assert!(!t.segments_used.is_empty());
    }

    #[test]
    fn covers_x_at_mean_speed() {
        for &(x, v, n) in &[
            (350.0, 8.0, 100),
            (210.0, 5.0, 50),
            (1000.0, 12.0, 300),
            (2100.0, 14.0, 400),
            (700.0, 3.0, 2),
            (20.0, 1.0, 7),
        ] {
            let t = TypicalProfile::build(ftp75(), x, v, n).unwrap();
            check_request(&t, x, v, n);
            assert_eq!(t.cycle_name, "FTP-75");
        }
    }

    #[test]
    fn x350_on_ftp75_keeps_only_segments_within_20_percent() {
        let t = TypicalProfile::build(ftp75(), 350.0, 8.0, 100).unwrap();
        assert!(!t.used_fallback);
        assert!(!t.segments_used.is_empty());
        let segs = ftp75().segments();
        for (&i, &d) in t.segments_used.iter().zip(&t.segment_distances_m) {
            assert_eq!(segs[i].distance_m, d);
            assert!((280.0..=420.0).contains(&d), "{d}");
        }
        // …and all such segments are kept.
        let expected: Vec<usize> = (0..segs.len())
            .filter(|&i| (segs[i].distance_m - 350.0).abs() <= 70.0)
            .collect();
        assert_eq!(t.segments_used, expected);
    }

    #[test]
    fn ftp75_kept_segment_counts() {
        // FTP-75 has 22 stop-to-stop segments (17 UDDS + 5 repeated in the hot start).
        assert_eq!(ftp75().segments().len(), 22);
        for &(x, kept) in &[(210.0, 3), (350.0, 4), (700.0, 5), (1000.0, 2), (2100.0, 1)] {
            let t = TypicalProfile::build(ftp75(), x, 8.0, 100).unwrap();
            assert!(!t.used_fallback, "X = {x}");
            assert_eq!(t.segments_used.len(), kept, "X = {x}");
            assert!(t
                .segment_distances_m
                .iter()
                .all(|d| (d - x).abs() <= 0.2 * x));
        }
    }

    #[test]
    fn fallback_when_no_segment_in_window() {
        let t = TypicalProfile::build(udds(), 20_000.0, 10.0, 200).unwrap();
        assert!(t.used_fallback);
        assert_eq!(t.segments_used.len(), 3);
        check_request(&t, 20_000.0, 10.0, 200);
        // The three longest UDDS segments are the nearest to 20 km, nearest first.
        let segs = udds().segments();
        let mut by_len: Vec<usize> = (0..segs.len()).collect();
        by_len.sort_by(|&a, &b| segs[b].distance_m.total_cmp(&segs[a].distance_m));
        assert_eq!(t.segments_used, by_len[..3]);
        assert!(t.segment_distances_m.windows(2).all(|w| w[0] >= w[1]));

        let opts = TypicalOptions {
            fallback_count: 1,
            ..TypicalOptions::default()
        };
        let t = TypicalProfile::build_with(udds(), 20_000.0, 10.0, 200, &opts).unwrap();
        assert_eq!(t.segments_used, by_len[..1]);
    }

    #[test]
    fn single_segment_shape_is_reproduced() {
        // A cycle with one triangular segment: the typical profile on the same
        // grid is that segment exactly.
        let c = DriveCycle {
            name: "tri".into(),
            dt_s: 1.0,
            speeds_mps: vec![0.0, 0.0, 1.0, 2.0, 3.0, 4.0, 3.0, 2.0, 1.0, 0.0, 0.0],
        };
        let seg = &c.segments()[0];
        assert_eq!(seg.distance_m, 16.0);
        let t = TypicalProfile::build(&c, 16.0, 2.0, 8).unwrap();
        assert!(!t.used_fallback);
        assert_eq!(t.segments_used, vec![0]);
        for (a, b) in t.profile.speeds_mps.iter().zip(&seg.speeds_mps) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn tolerance_option_widens_the_window() {
        let narrow = TypicalProfile::build(ftp75(), 350.0, 8.0, 100).unwrap();
        let wide = TypicalProfile::build_with(
            ftp75(),
            350.0,
            8.0,
            100,
            &TypicalOptions {
                tolerance: 0.5,
                ..TypicalOptions::default()
            },
        )
        .unwrap();
        assert!(wide.segments_used.len() > narrow.segments_used.len());
        assert!(narrow
            .segments_used
            .iter()
            .all(|i| wide.segments_used.contains(i)));
    }

    #[test]
    fn errors_name_field_and_value() {
        let c = ftp75();
        let msg = |r: Result<TypicalProfile, TypicalError>| r.unwrap_err().to_string();
        let m = msg(TypicalProfile::build(c, 0.0, 8.0, 100));
        assert!(m.contains("distance_m") && m.contains("= 0"), "{m}");
        let m = msg(TypicalProfile::build(c, -5.0, 8.0, 100));
        assert!(m.contains("distance_m") && m.contains("-5"), "{m}");
        let m = msg(TypicalProfile::build(c, f64::NAN, 8.0, 100));
        assert!(m.contains("distance_m") && m.contains("NaN"), "{m}");
        let m = msg(TypicalProfile::build(c, 350.0, 0.0, 100));
        assert!(m.contains("avg_speed_mps") && m.contains("= 0"), "{m}");
        let m = msg(TypicalProfile::build(c, 350.0, f64::INFINITY, 100));
        assert!(m.contains("avg_speed_mps") && m.contains("inf"), "{m}");
        let m = msg(TypicalProfile::build(c, 350.0, 8.0, 0));
        assert!(m.contains("n_steps") && m.contains("= 0"), "{m}");
        let m = msg(TypicalProfile::build(c, 350.0, 8.0, 1));
        assert!(m.contains("n_steps") && m.contains("= 1"), "{m}");
        let bad = |o: TypicalOptions| msg(TypicalProfile::build_with(c, 350.0, 8.0, 100, &o));
        let d = TypicalOptions::default;
        assert!(bad(TypicalOptions {
            tolerance: -0.1,
            ..d()
        })
        .contains("tolerance"));
        assert!(bad(TypicalOptions {
            fallback_count: 0,
            ..d()
        })
        .contains("fallback_count"));
        assert!(bad(TypicalOptions {
            resolution: 1,
            ..d()
        })
        .contains("resolution"));

        let still = DriveCycle {
            name: "parked".into(),
            dt_s: 1.0,
            speeds_mps: vec![0.0; 10],
        };
        let e = TypicalProfile::build(&still, 350.0, 8.0, 100).unwrap_err();
        assert!(matches!(e, TypicalError::NoSegments { .. }));
        assert!(e.to_string().contains("parked"));
    }

    proptest! {
        #[test]
        fn prop_covers_x_at_mean_speed(
            x in 100.0f64..=3000.0,
            v_avg in 3.0f64..=15.0,
            n in 20usize..=400,
        ) {
            let t = TypicalProfile::build(ftp75(), x, v_avg, n).unwrap();
            let p = &t.profile;
            prop_assert_eq!(p.steps(), n);
            prop_assert_eq!(p.speeds_mps[0], 0.0);
            prop_assert_eq!(p.speeds_mps[n], 0.0);
            prop_assert!(p.speeds_mps.iter().all(|v| v.is_finite() && *v >= 0.0));
            prop_assert!(((p.distance_m() - x) / x).abs() < 1e-9);
            prop_assert!(((p.mean_speed_mps() - v_avg) / v_avg).abs() < 1e-9);
            if !t.used_fallback {
                prop_assert!(t.segment_distances_m.iter().all(|d| (d - x).abs() <= 0.2 * x));
            }
        }
    }
}
