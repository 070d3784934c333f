//! The planner: global initializer (coarse DP) + SQP polish for a cold start, and the
//! warm-start entry point for receding-horizon re-planning.

use crate::dp::{self, DpSettings};
use crate::problem::{Grid, Problem};

/// Grid of the first polish on fine problems.
pub const COARSE_STEPS: usize = 60;
use crate::profile::SpeedProfile;
use crate::sqp::{self, Multipliers, NoClock, Sqp, SqpResult, SqpSettings, StartPoint, Stopwatch};

/// How a plan was initialized.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// Coarse DP over speed × distance, resampled and projected.
    Dp,
    /// A given guess (warm start).
    Warm,
    /// The fastest feasible profile scaled down (used when the DP finds no path).
    Fallback,
}

/// A plan: the SQP result and how it was started.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The SQP result (profile, energies, iterations, status, multipliers).
    pub result: SqpResult,
    /// How it was initialized.
    pub start: Start,
}

/// Cold and warm planning with a reusable SQP workspace.
#[derive(Debug)]
pub struct Planner {
    sqp: Sqp,
}

impl Default for Planner {
    fn default() -> Self {
        Self::new(SqpSettings::default())
    }
}

/// A feasible seed when the DP cannot provide one: the fastest profile blended with the
/// slowest so that it covers the distance.
pub fn feasible_seed(problem: &Problem) -> SpeedProfile {
    let (fast, _) = problem.fastest_profile(problem.n_steps, problem.dt_s);
    let slow = problem.slowest_profile(problem.n_steps, problem.dt_s);
    let (df, ds) = (fast.distance_m(), slow.distance_m());
    let a = if df > ds { ((problem.distance_m() - ds) / (df - ds)).clamp(0.0, 1.0) } else { 1.0 };
    let speeds = fast.speeds_mps.iter().zip(&slow.speeds_mps).map(|(f, s)| a * f + (1.0 - a) * s).collect();
    SpeedProfile::new(problem.dt_s, speeds)
}

impl Planner {
    /// A planner with the given SQP settings.
    pub fn new(settings: SqpSettings) -> Self {
        Self { sqp: Sqp::new(settings) }
    }

    /// The SQP settings (mutable, e.g. to change the time budget).
    pub fn settings_mut(&mut self) -> &mut SqpSettings {
        &mut self.sqp.settings
    }

    /// Cold start: coarse DP → resample → project → SQP.
    pub fn plan(&mut self, problem: &Problem) -> Plan {
        self.plan_with_clock(problem, &NoClock)
    }

    /// [`Planner::plan`] with an injected stopwatch (for solve times and budgets).
    pub fn plan_with_clock(&mut self, problem: &Problem, clock: &dyn Stopwatch) -> Plan {
        let (seed, start) = match dp::solve(problem, &DpSettings::coarse(problem)) {
            Some(sol) => (sol.profile, Start::Dp),
            None => (feasible_seed(problem), Start::Fallback),
        };
        // On fine grids, polish on a coarse grid first: each QP costs about linearly in N,
        // and the coarse optimum is already in the right basin.
        if problem.n_steps > 2 * COARSE_STEPS {
            let mut coarse_req = problem.request.clone();
            coarse_req.grid = Grid::Steps(COARSE_STEPS);
            if let Ok(coarse) = Problem::new(problem.vehicle.clone(), problem.powertrain.clone(), coarse_req) {
                let mut coarse_planner = Planner::new(self.sqp.settings.clone());
                let pre = coarse_planner.polish_with_clock(&coarse, &seed, None, start, clock);
                let mut plan = self.polish_with_clock(problem, &pre.result.profile, None, start, clock);
                plan.result.iterations += pre.result.iterations;
                return plan;
            }
        }
        self.polish_with_clock(problem, &seed, None, start, clock)
    }

    /// Polishes any guess (resampled to the problem's grid and projected) with the SQP.
    pub fn polish(&mut self, problem: &Problem, guess: &SpeedProfile) -> Plan {
        self.polish_with_clock(problem, guess, None, Start::Warm, &NoClock)
    }

    /// Warm start from a previous plan shifted by `shift_s` seconds: its profile from
    /// `t = shift_s` on, resampled to the new problem's grid, with its multipliers.
    pub fn replan(&mut self, problem: &Problem, previous: &SqpResult, shift_s: f64, clock: &dyn Stopwatch) -> Plan {
        let old = &previous.profile;
        let n = problem.n_steps;
        let dt = problem.dt_s;
        let mut speeds: Vec<f64> = (0..=n).map(|k| old.speed_at(shift_s + k as f64 * dt)).collect();
        speeds[0] = problem.v0_mps();
        speeds[n] = 0.0;
        let guess = SpeedProfile::new(dt, speeds);
        let mult = previous.multipliers.shifted(shift_s / old.dt_s, old.dt_s, dt, n);
        self.polish_with_clock(problem, &guess, Some(mult), Start::Warm, clock)
    }

    fn polish_with_clock(
        &mut self,
        problem: &Problem,
        guess: &SpeedProfile,
        multipliers: Option<Multipliers>,
        start: Start,
        clock: &dyn Stopwatch,
    ) -> Plan {
        let projected = sqp::project(problem, guess)
            .or_else(|| sqp::project(problem, &feasible_seed(problem)))
            .unwrap_or_else(|| feasible_seed(problem));
        let result = self.sqp.solve(problem, &StartPoint { profile: projected, multipliers }, clock);
        Plan { result, start }
    }
}
