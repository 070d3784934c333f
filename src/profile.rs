//! Speed profiles on a uniform time grid.

use serde::{Deserialize, Serialize};

/// A speed profile `v_0 … v_N` sampled every `dt_s` seconds (N steps, N + 1 nodes).
///
/// Distance uses the trapezoidal rule everywhere in the project:
/// `x_N = Σ_n ½·(v_n + v_{n+1})·Δt`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedProfile {
    /// Step length Δt, s.
    pub dt_s: f64,
    /// Node speeds `v_0 … v_N`, m/s.
    pub speeds_mps: Vec<f64>,
}

impl SpeedProfile {
    /// Creates a profile from its step and node speeds.
    pub fn new(dt_s: f64, speeds_mps: Vec<f64>) -> Self {
        Self { dt_s, speeds_mps }
    }

    /// Number of steps N.
    pub fn steps(&self) -> usize {
        self.speeds_mps.len().saturating_sub(1)
    }

    /// Duration `N·Δt`, s.
    pub fn duration_s(&self) -> f64 {
        self.steps() as f64 * self.dt_s
    }

    /// Trapezoidal distance, m.
    pub fn distance_m(&self) -> f64 {
        self.speeds_mps
            .windows(2)
            .map(|w| 0.5 * (w[0] + w[1]) * self.dt_s)
            .sum()
    }

    /// Cumulative trapezoidal distance at every node (first entry 0), m.
    pub fn cumulative_distance_m(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.speeds_mps.len());
        let mut x = 0.0;
        out.push(0.0);
        for w in self.speeds_mps.windows(2) {
            x += 0.5 * (w[0] + w[1]) * self.dt_s;
            out.push(x);
        }
        out
    }

    /// Mean speed `distance / duration`, m/s.
    pub fn mean_speed_mps(&self) -> f64 {
        self.distance_m() / self.duration_s()
    }

    /// Speed at time `t` by linear interpolation (clamped to the ends), m/s.
    pub fn speed_at(&self, t_s: f64) -> f64 {
        let n = self.steps();
        if n == 0 {
            return self.speeds_mps.first().copied().unwrap_or(0.0);
        }
        let u = (t_s / self.dt_s).clamp(0.0, n as f64);
        let k = (u.floor() as usize).min(n - 1);
        let f = u - k as f64;
        self.speeds_mps[k] * (1.0 - f) + self.speeds_mps[k + 1] * f
    }

    /// Distance covered by time `t` (clamped to the ends): the integral of the linearly
    /// interpolated speed, so that at the nodes it equals the trapezoidal
    /// [`SpeedProfile::cumulative_distance_m`], m.
    pub fn distance_at(&self, t_s: f64) -> f64 {
        let n = self.steps();
        if n == 0 || t_s.is_nan() || t_s <= 0.0 {
            return 0.0;
        }
        let u = (t_s / self.dt_s).min(n as f64);
        let k = (u.floor() as usize).min(n - 1);
        let f = u - k as f64;
        let full: f64 = self.speeds_mps[..=k]
            .windows(2)
            .map(|w| 0.5 * (w[0] + w[1]) * self.dt_s)
            .sum();
        let (a, b) = (self.speeds_mps[k], self.speeds_mps[k + 1]);
        // ∫₀^{f·Δt} (a + (b − a)·s/Δt) ds
        full + (a * f + 0.5 * (b - a) * f * f) * self.dt_s
    }

    /// Resamples to `n_steps` steps over the same duration by linear interpolation.
    pub fn resample(&self, n_steps: usize) -> SpeedProfile {
        let dt = self.duration_s() / n_steps as f64;
        let speeds = (0..=n_steps)
            .map(|k| self.speed_at(k as f64 * dt))
            .collect();
        SpeedProfile::new(dt, speeds)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_distance_and_resample() {
        let p = SpeedProfile::new(1.0, vec![0.0, 2.0, 2.0, 0.0]);
        assert!((p.distance_m() - 4.0).abs() < 1e-12);
        assert_eq!(p.cumulative_distance_m(), vec![0.0, 1.0, 3.0, 4.0]);
        let r = p.resample(6);
        assert_eq!(r.steps(), 6);
        assert!((r.dt_s - 0.5).abs() < 1e-12);
        assert!((r.speed_at(0.5) - 1.0).abs() < 1e-12);
        assert!((r.distance_m() - 4.0).abs() < 1e-12);
    }

    #[test]
    fn distance_at_integrates_the_interpolated_speed() {
        let p = SpeedProfile::new(1.0, vec![0.0, 2.0, 2.0, 0.0]);
        for (k, c) in p.cumulative_distance_m().iter().enumerate() {
            assert!((p.distance_at(k as f64) - c).abs() < 1e-12, "node {k}");
        }
        // Half of the first step: ∫₀^0.5 2s ds = 0.25.
        assert!((p.distance_at(0.5) - 0.25).abs() < 1e-12);
        assert!((p.distance_at(2.5) - (3.0 + 0.75)).abs() < 1e-12);
        assert_eq!(p.distance_at(-1.0), 0.0);
        assert!((p.distance_at(10.0) - 4.0).abs() < 1e-12);
        assert!(p.distance_at(f64::NAN) == 0.0);
    }
}
