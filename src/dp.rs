//! Dynamic programming over speed × distance: the global initializer of the planner
//! and, on a fine grid, the reference ("oracle") solution in tests.
//!
//! Stages are `K` equal time steps over the problem's duration. The state at stage `k`
//! is a speed on the grid `v_i = i·Δv` (`i = 0 … ⌈v_max/Δv⌉`) and the distance covered
//! `x ∈ [0, X]`, kept continuous: the value function `V_k(v_i, x)` is stored on `n_x`
//! distance nodes and linearly interpolated between them. A transition `v_i → v_j` costs
//! the battery energy of that step from [`EnergyModel`] (eq. 10, without the transient
//! penalty, which depends on the previous step) and covers `½(v_i + v_j)·Δt`; it is
//! allowed only within the acceleration bounds and the motor envelope. At the last stage
//! the vehicle must be at rest; a shortfall in distance costs `W·(X − x)` with `W` far
//! above the energy of driving a metre, so the optimum ends at `X` to within the grid.
//!
//! The grid error is of order `Δv`: a speed grid cannot represent coasting except by
//! alternating small positive and negative forces, which an η-map charges `1/η` and
//! refunds only `η`. A raw DP path is therefore a seed (and an upper bound), not the
//! optimum; polished by the SQP it is the reference the planner is tested against.
//!
//! [`solve_relaxed`] drops the distance from the state and prices it instead: each
//! transition costs `E − λ·d`, and a bisection on the multiplier `λ` brackets `X`. With
//! the speed alone as state a pass is `O(N·n_v)` transitions, so the grid can be fine
//! (Δv = 0.1 m/s) at one stage per step of the problem, where the speed × distance DP
//! would need hundreds of megabytes.
//!
//! The relaxation has a duality gap: at the multiplier its optimum may jump over `X`
//! (on 2100 m trips from a short path to 2210–2800 m). [`solve_binned`] puts the
//! distance back into the state, in coarse bins (`Δb = X/50`), and keeps in each state
//! the path of least `E − λ·x` at the relaxed multiplier: two paths in one bin are
//! compared at the price of their distance difference, so the bins can be coarse. It
//! prunes the states whose Lagrangian plus the relaxed DP's cost to go (a lower bound on
//! the rest of any path) exceeds the relaxed optimum by more than a slack, and doubles
//! the slack until some path survives to the stop.

use crate::energy::EnergyModel;
use crate::problem::Problem;
use crate::profile::SpeedProfile;

/// Most stages of [`DpSettings::per_step`]. The value function takes
/// `(K + 1)·(⌈v_max/Δv⌉ + 1)·n_x` doubles: at K = 300, v_max = 20 m/s, Δv = 0.2 m/s and
/// 800 nodes, 195 MB while the DP runs; longer problems get stages of several steps.
pub const PER_STEP_MAX_STAGES: usize = 300;

/// Speed step of [`DpSettings::glide_resolving`], m/s.
pub const GLIDE_SPEED_STEP_MPS: f64 = 0.1;

/// Most steps of a problem that [`DpSettings::glide_resolving`] seeds.
pub const GLIDE_MAX_STAGES: usize = 150;

/// DP grid settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DpSettings {
    /// Number of time stages `K`.
    pub stages: usize,
    /// Speed grid step `Δv`, m/s.
    pub speed_step_mps: f64,
    /// Number of distance nodes `n_x` of the value function.
    pub distance_nodes: usize,
}

impl DpSettings {
    /// The coarse grid used as the planner's global initializer.
    pub fn coarse(problem: &Problem) -> Self {
        let stages = problem
            .n_steps
            .min(40 + (problem.duration_s() / 10.0) as usize)
            .max(2);
        Self {
            stages,
            speed_step_mps: 0.5,
            distance_nodes: 160,
        }
    }

    /// One stage per problem step (at most [`PER_STEP_MAX_STAGES`]), Δv = 0.2 m/s, 800
    /// distance nodes: a seed of the planner on problems whose grid is much finer than
    /// [`DpSettings::coarse`].
    pub fn per_step(problem: &Problem) -> Self {
        Self {
            stages: problem.n_steps.min(PER_STEP_MAX_STAGES),
            speed_step_mps: 0.2,
            distance_nodes: 800,
        }
    }

    /// One stage per problem step on a fine speed grid, [`GLIDE_SPEED_STEP_MPS`], with 200
    /// distance nodes — only where a step is long enough for coasting at the average
    /// speed to lose at least one speed step ([`Problem::coast_next`]), so that the DP can
    /// represent a glide, and the problem has at most [`GLIDE_MAX_STAGES`] steps; `None`
    /// elsewhere.
    ///
    /// Measured on the peer sweep's misses at N = 100 (7 problems, 700 and 2100 m, steps
    /// of 1–3 s, where the planner ended 0.17–2.42 % above the polished fine oracle): this
    /// seed, polished, ended 1.17 % below the best known to 0.56 % above it (−0.14,
    /// −0.04, +0.03, −0.10, −1.17, +0.56 and +0.24 %), in 0.15–0.27 s of DP. The speed
    /// step is what matters: with Δv = 0.2 m/s and 800 nodes the same seeds ended 0.73–
    /// 4.66 % above. At N = 300 (steps of 0.7–1 s, coasting losing 0.08–0.12 m/s per step)
    /// the same grid polished to 0.8–47 % above the best on the 10 misses there, also on
    /// 2100 m at 7 m/s, whose 1 s steps pass the first test (hence the cap on stages).
    pub fn glide_resolving(problem: &Problem) -> Option<Self> {
        let v = problem.distance_m() / problem.duration_s();
        let drop = v - problem.coast_next(v, problem.dt_s);
        (drop >= GLIDE_SPEED_STEP_MPS && problem.n_steps <= GLIDE_MAX_STAGES).then_some(Self {
            stages: problem.n_steps,
            speed_step_mps: GLIDE_SPEED_STEP_MPS,
            distance_nodes: 200,
        })
    }

    /// The fine grid used as the test oracle: one stage per problem step, Δv = 0.1 m/s,
    /// 1600 distance nodes — twice as fine in speed and in distance as
    /// [`DpSettings::per_step`], so that the oracle is never one of the planner's own
    /// seeds. Uncapped, for tests and benchmarks only: at N = 300 and v_max = 20 m/s its
    /// value function holds 775 MB while it runs.
    pub fn fine(problem: &Problem) -> Self {
        Self {
            stages: problem.n_steps,
            speed_step_mps: 0.1,
            distance_nodes: 1600,
        }
    }
}

/// A DP solution.
#[derive(Debug, Clone)]
pub struct DpSolution {
    /// The optimal path on the DP's own grid (`stages` steps).
    pub profile: SpeedProfile,
    /// Its battery energy by the energy model, J.
    pub energy_j: f64,
    /// Distance the path covers minus `X`, m.
    pub distance_error_m: f64,
}

const BIG: f64 = 1e30;

/// The allowed transitions of one step of `dt` from a speed `va` to the grid `speeds`
/// (equally spaced from 0): `(j, battery energy J, distance m)` for every `speeds[j]`
/// within the acceleration bounds and the motor envelope, by `model` (eq. 10 and the
/// trapezoidal distance).
fn transitions(
    problem: &Problem,
    model: &EnergyModel,
    speeds: &[f64],
    dt: f64,
    va: f64,
) -> Vec<(usize, f64, f64)> {
    let veh = &problem.vehicle;
    let (a_max, d_max) = (veh.max_accel_mps2, veh.max_decel_mps2);
    let n_v = speeds.len() - 1;
    let dv = speeds[1] - speeds[0];
    let lo = ((va - d_max * dt) / dv - 1e-9).ceil().max(0.0) as usize;
    let hi = (((va + a_max * dt) / dv + 1e-9).floor().max(0.0) as usize).min(n_v);
    (lo..=hi)
        .filter_map(|j| {
            let vb = speeds[j];
            let kin = model.kinematics(va, vb, dt);
            let m = &veh.motor;
            let p = kin.torque * kin.omega;
            if kin.torque > model.traction_torque_limit(kin.omega) * (1.0 + 1e-9)
                || kin.torque < -m.regen_torque_nm
                || p < -m.regen_power_w
            {
                return None;
            }
            let b = model.branches(&kin, dt);
            Some((j, b.fwd.max(b.reg), 0.5 * (va + vb) * dt))
        })
        .collect()
}

/// The value table of [`solve_with`], kept between solves so that a planner that runs
/// several DPs per plan writes into memory it already has: a fresh table of 30–80 MB
/// (2100 m on the seed grids) is mapped page by page on first touch, and the replay of
/// the FTP-75 bag spent 9 % of its time in those page faults (426 000 of them, all in
/// this table). The table grows to the largest DP solved and stays that size.
#[derive(Default, Clone)]
pub struct DpWorkspace {
    /// `values[(K − k) · stride + i · n_x + jx]`: cost to go from stage `k` of `K`, speed
    /// node `i`, distance node `jx` — the last stage first, so that the table is written
    /// (and its pages touched) stage by stage as the backward pass reaches them.
    values: Vec<f64>,
}

impl std::fmt::Debug for DpWorkspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DpWorkspace")
            .field("capacity", &self.values.capacity())
            .finish()
    }
}

/// Solves the DP. Returns `None` if no grid path reaches the stop (grid too coarse).
pub fn solve(problem: &Problem, settings: &DpSettings) -> Option<DpSolution> {
    solve_with(problem, settings, &mut DpWorkspace::default())
}

/// [`solve`] in a given workspace (the same result).
pub fn solve_with(
    problem: &Problem,
    settings: &DpSettings,
    workspace: &mut DpWorkspace,
) -> Option<DpSolution> {
    solve_with_until(problem, settings, workspace, &mut || false)
}

/// [`solve_with`], given up (`None`) once `stop` returns `true`; it is asked before each
/// stage of the backward pass, so that a planner under a time budget (which passes its
/// deadline: the core reads no clock) overruns it by one stage at most.
pub fn solve_with_until(
    problem: &Problem,
    settings: &DpSettings,
    workspace: &mut DpWorkspace,
    stop: &mut dyn FnMut() -> bool,
) -> Option<DpSolution> {
    let k_stages = settings.stages.max(2);
    let dt = problem.duration_s() / k_stages as f64;
    let x_total = problem.distance_m();
    let v_max = problem.v_max_mps;
    let n_v = ((v_max / settings.speed_step_mps).ceil() as usize).max(1);
    let dv = v_max / n_v as f64;
    let speeds: Vec<f64> = (0..=n_v).map(|i| i as f64 * dv).collect();
    let n_x = settings.distance_nodes.max(2);
    let dx = x_total / (n_x - 1) as f64;
    let model = EnergyModel {
        penalty: Default::default(),
        ..problem.energy_model()
    };
    let veh = &problem.vehicle;
    let a_max = veh.max_accel_mps2;
    let transitions = |va: f64| transitions(problem, &model, &speeds, dt, va);
    let table: Vec<Vec<(usize, f64, f64)>> = speeds.iter().map(|&v| transitions(v)).collect();
    // Reachability bound on speed at each stage (prunes states).
    let (fast, _) = problem.fastest_profile(k_stages, dt);
    let cap: Vec<usize> = fast
        .speeds_mps
        .iter()
        .map(|&u| (((u / dv) + 1e-6).floor() as usize + 1).min(n_v))
        .collect();

    // Energy of a metre at the most expensive plausible rate sets the shortfall weight.
    let w_short = 50.0 * veh.effective_mass_kg() * a_max.max(1.0);
    let interp = |vf: &[f64], x: f64| -> f64 {
        if x > x_total + 1e-9 * x_total.max(1.0) {
            return BIG;
        }
        let u = (x / dx).clamp(0.0, (n_x - 1) as f64);
        let j = (u.floor() as usize).min(n_x - 2);
        let f = u - j as f64;
        vf[j] * (1.0 - f) + vf[j + 1] * f
    };

    // values[(k_stages − k) * stride + i * n_x + jx], grown by one stage at a time, so
    // that a stop is not held up by writing the whole table first (a seed DP at 2100 m,
    // Δt = 0.5 s, written whole, ran 17 ms past a 50 ms deadline).
    let stride = (n_v + 1) * n_x;
    let slot = |k: usize| (k_stages - k) * stride;
    let values = &mut workspace.values;
    values.clear();
    values.resize(stride, BIG);
    for (jx, v) in values[..n_x].iter_mut().enumerate() {
        *v = w_short * (x_total - jx as f64 * dx);
    }
    // Distance window of each stage: no more than the fastest profile has covered, and
    // no less than X minus what the fastest profile could still cover.
    let cum = fast.cumulative_distance_m();
    let total_fast = *cum.last().unwrap_or(&0.0);
    let window: Vec<(usize, usize)> = cum
        .iter()
        .map(|&c| {
            let x_hi = c.min(x_total);
            let x_lo = (x_total - (total_fast - c)).max(0.0);
            let lo = ((x_lo / dx).floor() as usize).saturating_sub(1);
            let hi = ((x_hi / dx).ceil() as usize + 1).min(n_x);
            (lo.min(hi), hi)
        })
        .collect();
    for k in (1..k_stages).rev() {
        if stop() {
            return None;
        }
        let (wlo, whi) = window[k];
        values.resize(slot(k) + stride, BIG);
        let (head, tail) = values.split_at_mut(slot(k));
        let stage = Stage {
            next: &head[slot(k + 1)..],
            table: &table,
            rows: cap[k].min(n_v) + 1,
            cap_next: cap[k + 1],
            n_x,
            dx,
            window: (wlo, whi),
        };
        stage.relax(&mut tail[..stride]);
    }

    // Forward rollout with the continuous distance.
    let mut path = Vec::with_capacity(k_stages + 1);
    let v0 = problem.v0_mps();
    path.push(v0);
    let mut x = 0.0;
    let first = transitions(v0);
    let choose = |k: usize, options: &[(usize, f64, f64)], x: f64| -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64, f64)> = None;
        for &(j, cost, dist) in options {
            if j > cap[k + 1] {
                continue;
            }
            let vf = &values[slot(k + 1) + j * n_x..][..n_x];
            let val = cost + interp(vf, x + dist);
            if val < BIG / 2.0 && best.is_none_or(|b| val < b.1) {
                best = Some((j, val, dist));
            }
        }
        best.map(|(j, _, d)| (j, d))
    };
    let (mut i, d) = choose(0, &first, x)?;
    x += d;
    path.push(speeds[i]);
    for k in 1..k_stages {
        let (j, d) = choose(k, &table[i], x)?;
        i = j;
        x += d;
        path.push(speeds[i]);
    }
    if i != 0 {
        return None;
    }
    let profile = SpeedProfile::new(dt, path);
    let energy_j = model.evaluate(&profile).total_j;
    Some(DpSolution {
        distance_error_m: profile.distance_m() - x_total,
        profile,
        energy_j,
    })
}

/// One backward stage of [`solve_with_until`]: the values of stage `k + 1` (`next`,
/// `n_x` nodes per speed) and what `V_k` needs of them.
struct Stage<'a> {
    next: &'a [f64],
    /// Transitions `(j, cost, distance)` from each speed.
    table: &'a [Vec<(usize, f64, f64)>],
    /// Speeds of stage `k` below the reachability cap.
    rows: usize,
    /// The reachability cap of stage `k + 1`.
    cap_next: usize,
    n_x: usize,
    dx: f64,
    /// The distance nodes of stage `k` computed, `lo..hi`.
    window: (usize, usize),
}

impl Stage<'_> {
    /// `V_k(v_i, x) = min_j [E(v_i, v_j) + V_{k+1}(v_j, x + d(v_i, v_j))]` into `cur`
    /// (`BIG` on entry), `V_{k+1}` linearly interpolated between its nodes. The DPs'
    /// time is spent here (the seed DPs of a cold start, tens of milliseconds): on
    /// x86-64 it runs compiled for AVX-512 or AVX2 where the CPU has them (eight or four
    /// values per instruction instead of SSE2's two); each value is the same sum and the
    /// same minimum either way.
    fn relax(&self, cur: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, checked just above.
            return unsafe { self.relax_avx512(cur) };
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.relax_avx2(cur) };
        }
        self.relax_portable(cur);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn relax_avx2(&self, cur: &mut [f64]) {
        self.relax_portable(cur);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn relax_avx512(&self, cur: &mut [f64]) {
        self.relax_portable(cur);
    }

    #[inline(always)]
    fn relax_portable(&self, cur: &mut [f64]) {
        let (n_x, dx, (wlo, whi)) = (self.n_x, self.dx, self.window);
        for (i, options) in self.table.iter().enumerate().take(self.rows) {
            for &(j, cost, dist) in options {
                if j > self.cap_next {
                    continue;
                }
                let vf = &self.next[j * n_x..(j + 1) * n_x];
                // x_jx + dist falls between nodes jx + o and jx + o + 1 at fraction f.
                let u = dist / dx;
                let o = u.floor() as usize;
                let f = u - o as f64;
                let row = &mut cur[i * n_x..(i + 1) * n_x];
                let end = n_x.saturating_sub(o + 1).min(whi);
                // A select rather than a conditional store, so that the loop vectorizes
                // (a minimum with unconditional stores).
                if wlo < end {
                    let (lo_v, hi_v) = (&vf[wlo + o..end + o], &vf[wlo + o + 1..end + o + 1]);
                    for ((r, &a), &b) in row[wlo..end].iter_mut().zip(lo_v).zip(hi_v) {
                        let val = cost + a * (1.0 - f) + b * f;
                        *r = if val < *r { val } else { *r };
                    }
                }
                // Landing exactly on the last node (f ≈ 0) is allowed too.
                if o < n_x && f < 1e-9 {
                    let jx = n_x - 1 - o;
                    let val = cost + vf[n_x - 1];
                    if val < row[jx] {
                        row[jx] = val;
                    }
                }
            }
        }
    }
}

/// A solution of the relaxed DP ([`solve_relaxed`]): the grid paths on either side of the
/// distance at the multiplier found.
#[derive(Debug, Clone)]
pub struct RelaxedSolution {
    /// The path at the smallest multiplier found whose path covers at least `X`.
    pub over: DpSolution,
    /// The path at the largest multiplier found whose path covers less than `X` (it may
    /// stand still throughout: its projection onto the distance is then the
    /// least-squares profile that covers it, a seed of its own), if any multiplier gave
    /// one.
    pub under: Option<DpSolution>,
    /// The multiplier of `over`, J/m.
    pub multiplier_j_per_m: f64,
    /// Backward passes run.
    pub passes: usize,
    /// Whether the search ran to its end ([`solve_relaxed_until`] may stop it early).
    pub complete: bool,
}

/// Most backward passes of [`solve_relaxed`]'s search for the multiplier.
const RELAXED_MAX_PASSES: usize = 80;

/// Speed step of the planner's [`solve_relaxed`] seeds, m/s.
pub const RELAXED_SPEED_STEP_MPS: f64 = 0.1;

/// Relative width of the multiplier bracket at which [`solve_relaxed`] stops.
pub const RELAXED_LAMBDA_TOL: f64 = 1e-3;

/// The DP with the distance constraint relaxed by a multiplier: one stage per step of
/// the problem, the state the speed alone on the grid `v_i = i·Δv`, and each transition
/// charged its battery energy minus `λ` times its distance,
///
/// ```text
/// V_N(v) = 0 if v = 0, ∞ otherwise;   V_k(v_i) = min_j [ E(v_i, v_j) − λ·d(v_i, v_j) + V_{k+1}(v_j) ]
/// ```
///
/// with the transitions of [`solve`]. The distance `D(λ)` of the optimal path grows with
/// `λ`; a bisection on `λ` brackets `X`. Without a distance dimension a pass costs
/// `O(N·n_v·n_t)` (`n_t` transitions per speed), so the speed grid can be fine at the
/// problem's own step. `D(λ)` jumps where two paths tie, so neither bracketing path need
/// cover exactly `X` (the relaxation's duality gap); both are seeds to be moved onto the
/// distance and polished. The road grade and the transient penalty are left out, as in
/// [`solve`]. `None` when no grid path reaches the stop or none covers `X`.
pub fn solve_relaxed(problem: &Problem, speed_step_mps: f64) -> Option<RelaxedSolution> {
    solve_relaxed_until(problem, speed_step_mps, &mut || false)
}

/// [`solve_relaxed`], stopped early once `stop` returns `true`; it is asked before each
/// backward pass. Stopped during the bisection, the result is the bracket found so far
/// (`complete` false: the multiplier is known to less than [`RELAXED_LAMBDA_TOL`]);
/// stopped before any path covers `X`, `None`. A planner under a time budget passes its
/// deadline (the core reads no clock), so the DP overruns it by one pass at most.
pub fn solve_relaxed_until(
    problem: &Problem,
    speed_step_mps: f64,
    stop: &mut dyn FnMut() -> bool,
) -> Option<RelaxedSolution> {
    if stop() {
        return None;
    }
    let lattice = Lattice::new(problem, speed_step_mps);
    let x_total = lattice.x_total;
    let mut pass = Pass::new(&lattice);
    let mut run = |lambda: f64| -> Option<(Vec<f64>, f64)> {
        pass.backward(&lattice, lambda);
        pass.rollout(&lattice, lambda)
    };
    // Bracket λ* from the accelerate–cruise–brake profile's energy per metre, doubling
    // or halving, then bisect until the bracket is RELAXED_LAMBDA_TOL wide.
    let mut passes = 0;
    let mut under: Option<(f64, Vec<f64>)> = None;
    let mut over: Option<(f64, Vec<f64>)> = None;
    let mut lambda = problem
        .accelerate_cruise_brake()
        .map(|p| lattice.model.evaluate(&p).total_j / x_total)
        .filter(|l| l.is_finite() && *l > 0.0)
        .unwrap_or(100.0);
    let mut complete = true;
    while passes < RELAXED_MAX_PASSES && (over.is_none() || under.is_none()) {
        if stop() {
            complete = false;
            break;
        }
        passes += 1;
        let (path, x) = run(lambda)?;
        if x >= x_total {
            over = Some((lambda, path));
            lambda *= 0.5;
        } else {
            under = Some((lambda, path));
            lambda *= 2.0;
        }
        if over.is_some() && lambda < 1e-6 {
            break;
        }
    }
    let (mut hi, mut hi_path) = over?;
    let mut lo = under.as_ref().map_or(0.0, |u| u.0);
    while complete && passes < RELAXED_MAX_PASSES && hi - lo > RELAXED_LAMBDA_TOL * hi {
        if stop() {
            complete = false;
            break;
        }
        passes += 1;
        let mid = 0.5 * (lo + hi);
        let Some((path, x)) = run(mid) else { break };
        if x >= x_total {
            (hi, hi_path) = (mid, path);
        } else {
            lo = mid;
            under = Some((mid, path));
        }
    }
    Some(RelaxedSolution {
        over: lattice.solution(hi_path),
        under: under.map(|(_, p)| lattice.solution(p)),
        multiplier_j_per_m: hi,
        passes,
        complete,
    })
}

/// The grid of the per-step speed DPs ([`solve_relaxed`], [`solve_binned`]): one stage
/// per step of the problem, the speeds `v_i = i·Δv`, and every grid speed's transitions
/// as a dense row over the speeds it can reach in one step (cost `BIG` and distance 0
/// where the envelope forbids one).
struct Lattice<'a> {
    n: usize,
    dt: f64,
    x_total: f64,
    v0: f64,
    speeds: Vec<f64>,
    /// Row `i`: `(lo, start, len)`, the transitions to speeds `lo .. lo + len` held at
    /// `cost[start..start + len]` and `dist[start..start + len]`.
    rows: Vec<(usize, usize, usize)>,
    cost: Vec<f64>,
    dist: Vec<f64>,
    /// The transitions from the start speed `v0`, which need not be on the grid.
    first: Vec<(usize, f64, f64)>,
    /// The highest speed index reachable at each stage from `v0` from which the stop is
    /// still reachable.
    cap: Vec<usize>,
    model: EnergyModel<'a>,
}

impl<'a> Lattice<'a> {
    fn new(problem: &'a Problem, speed_step_mps: f64) -> Self {
        let n = problem.n_steps.max(1);
        let dt = problem.dt_s;
        let n_v = ((problem.v_max_mps / speed_step_mps).ceil() as usize).max(1);
        let dv = problem.v_max_mps / n_v as f64;
        let speeds: Vec<f64> = (0..=n_v).map(|i| i as f64 * dv).collect();
        let model = EnergyModel {
            penalty: Default::default(),
            ..problem.energy_model()
        };
        let mut rows: Vec<(usize, usize, usize)> = Vec::with_capacity(n_v + 1);
        let (mut cost, mut dist) = (Vec::new(), Vec::new());
        for &va in &speeds {
            let t = transitions(problem, &model, &speeds, dt, va);
            let (lo, hi) = match (t.first(), t.last()) {
                (Some(f), Some(l)) => (f.0, l.0),
                _ => (0, 0),
            };
            let start = cost.len();
            let len = if t.is_empty() { 0 } else { hi - lo + 1 };
            cost.resize(start + len, BIG);
            dist.resize(start + len, 0.0);
            for (j, c, d) in t {
                (cost[start + j - lo], dist[start + j - lo]) = (c, d);
            }
            rows.push((lo, start, len));
        }
        let first = transitions(problem, &model, &speeds, dt, problem.v0_mps());
        let (fast, _) = problem.fastest_profile(n, dt);
        let d_max = problem.vehicle.max_decel_mps2;
        let cap: Vec<usize> = (0..=n)
            .map(|k| {
                let u = fast.speeds_mps[k].min(d_max * (n - k) as f64 * dt);
                (((u / dv) + 1e-6).floor() as usize + 1).min(n_v)
            })
            .collect();
        Self {
            n,
            dt,
            x_total: problem.distance_m(),
            v0: problem.v0_mps(),
            speeds,
            rows,
            cost,
            dist,
            first,
            cap,
            model,
        }
    }

    fn width(&self) -> usize {
        self.speeds.len()
    }

    /// The transitions of row `i` that are allowed and stay within the cap of stage
    /// `k + 1`: `(j, cost, distance)`.
    fn row(&self, k: usize, i: usize) -> impl Iterator<Item = (usize, f64, f64)> + '_ {
        let (lo, start, len) = self.rows[i];
        let len = len.min((self.cap[k + 1] + 1).saturating_sub(lo));
        (0..len)
            .filter(move |&m| self.cost[start + m] < BIG)
            .map(move |m| (lo + m, self.cost[start + m], self.dist[start + m]))
    }

    fn solution(&self, path: Vec<f64>) -> DpSolution {
        let profile = SpeedProfile::new(self.dt, path);
        DpSolution {
            energy_j: self.model.evaluate(&profile).total_j,
            distance_error_m: profile.distance_m() - self.x_total,
            profile,
        }
    }
}

/// The value function of one backward pass over a [`Lattice`] at a multiplier `λ`:
/// `V_N(v) = 0` if `v = 0`, `∞` otherwise; `V_k(v_i) = min_j [E − λ·d + V_{k+1}(v_j)]`.
struct Pass {
    /// `values[k·w + i] = V_k(v_i)`.
    values: Vec<f64>,
    /// The transitions' costs at the current multiplier.
    adj: Vec<f64>,
}

impl Pass {
    fn new(lattice: &Lattice) -> Self {
        let w = lattice.width();
        let mut values = vec![BIG; (lattice.n + 1) * w];
        values[lattice.n * w] = 0.0;
        Self {
            values,
            adj: vec![0.0; lattice.cost.len()],
        }
    }

    fn backward(&mut self, lattice: &Lattice, lambda: f64) {
        let (n, w, cap) = (lattice.n, lattice.width(), &lattice.cap);
        for (a, (&c, &d)) in self
            .adj
            .iter_mut()
            .zip(lattice.cost.iter().zip(&lattice.dist))
        {
            *a = if c < BIG { c - lambda * d } else { BIG };
        }
        for k in (1..n).rev() {
            let (head, tail) = self.values.split_at_mut((k + 1) * w);
            let (cur, next) = (&mut head[k * w..], &tail[..w]);
            cur.fill(BIG);
            for (i, slot) in cur.iter_mut().enumerate().take(cap[k] + 1) {
                let (lo, start, len) = lattice.rows[i];
                let len = len.min((cap[k + 1] + 1).saturating_sub(lo));
                // A select rather than a branch, so that the loop vectorizes.
                *slot = self.adj[start..start + len]
                    .iter()
                    .zip(&next[lo..lo + len])
                    .fold(BIG, |m, (&a, &v)| {
                        let x = a + v;
                        if x < m {
                            x
                        } else {
                            m
                        }
                    });
            }
        }
    }

    /// `V_k(v_i)`.
    fn value(&self, lattice: &Lattice, k: usize, i: usize) -> f64 {
        self.values[k * lattice.width() + i]
    }

    /// `V_0(v0)`: the least `E − λ·D` of any grid path.
    fn start_value(&self, lattice: &Lattice, lambda: f64) -> f64 {
        lattice
            .first
            .iter()
            .filter(|o| o.0 <= lattice.cap[1])
            .map(|&(j, c, d)| c - lambda * d + self.value(lattice, 1, j))
            .fold(BIG, f64::min)
    }

    /// The path of the last backward pass (at `lambda`): the best transition of each
    /// stage from the state reached, and its distance. `None` if it does not stop.
    fn rollout(&self, lattice: &Lattice, lambda: f64) -> Option<(Vec<f64>, f64)> {
        let best_of = |k: usize, options: &mut dyn Iterator<Item = (usize, f64, f64)>| {
            options
                .filter(|o| o.0 <= lattice.cap[k + 1])
                .map(|(j, c, d)| (j, c - lambda * d + self.value(lattice, k + 1, j), d))
                .filter(|o| o.1 < BIG / 2.0)
                .min_by(|a, b| a.1.total_cmp(&b.1))
        };
        let (mut i, _, mut x) = best_of(0, &mut lattice.first.iter().copied())?;
        let mut path = Vec::with_capacity(lattice.n + 1);
        path.push(lattice.v0);
        path.push(lattice.speeds[i]);
        for k in 1..lattice.n {
            let (j, _, d) = best_of(k, &mut lattice.row(k, i))?;
            x += d;
            i = j;
            path.push(lattice.speeds[i]);
        }
        (i == 0).then_some((path, x))
    }
}

/// The DP over speed × distance with the distance in coarse bins, each transition priced
/// at the relaxed DP's multiplier: one stage per step of the problem, the speed on the
/// grid `v_i = i·Δv`, and the distance covered `x` kept exact along each path but
/// binned, `b = ⌊x / Δb⌋` with `Δb = X / n_b`. Forward, each state `(k, v_i, b)` keeps
/// the one path reaching it of least
///
/// ```text
/// L = E(path) − λ·x(path),
/// ```
///
/// the Lagrangian of [`solve_relaxed`] at its multiplier `λ`: two paths in the same
/// state are compared at the price of their distance difference, so the bins can be
/// coarse. The relaxation alone cannot reach a distance between its two bracketing
/// paths (on 2100 m trips its optimum jumps from standing still to 2210–2800 m); the
/// bins make the path end within `Δb` of `X`, and among the paths at rest at the last
/// stage with `|x − X| ≤ Δb` the one of least `L` is returned (to first order its energy
/// once moved onto `X`). The road grade and the transient penalty are left out, as in
/// [`solve`]. `None` when no grid path ends within `Δb` of `X`, or when the problem
/// has more than [`BINNED_MAX_STATES`] states.
pub fn solve_binned(
    problem: &Problem,
    speed_step_mps: f64,
    bins: usize,
    lambda_j_per_m: f64,
) -> Option<BinnedSolution> {
    solve_binned_from(problem, speed_step_mps, bins, lambda_j_per_m, 0)
}

/// [`solve_binned`] with its first `doublings` rounds skipped: the search starts at the
/// slack they would have reached. Any bound at or above the least one that finds a path
/// returns the same path (below), so the result is [`solve_binned`]'s; starting late only
/// costs time when an earlier round would have found it. The failed rounds took 40–60 %
/// of a binned DP's time at 2100 m (vehicle 1, maps type 2 and 5, Δt = 0.5 s: 2–3 of
/// 3–4 rounds), and the planner runs Δb = X/50 and then X/100 at the same multiplier,
/// the second from the first one's [`BinnedSolution::doublings`].
///
/// Why a larger bound changes nothing: a state is dropped when its Lagrangian plus the
/// relaxed cost to go exceeds the bound, and the cost to go is a lower bound along every
/// transition, so a label that only the larger bound keeps has `L` above the smaller
/// bound's limit in its state, as have all its successors; it loses every state to a
/// label the smaller bound keeps, and every path it ends is above the smaller bound's
/// optimum.
pub fn solve_binned_from(
    problem: &Problem,
    speed_step_mps: f64,
    bins: usize,
    lambda_j_per_m: f64,
    doublings: usize,
) -> Option<BinnedSolution> {
    if doublings >= BINNED_MAX_ROUNDS {
        return None;
    }
    let lattice = Lattice::new(problem, speed_step_mps);
    if lattice.n * lattice.width() * (bins.max(1) + 1) > BINNED_MAX_STATES {
        return None;
    }
    let mut pass = Pass::new(&lattice);
    pass.backward(&lattice, lambda_j_per_m);
    let floor = pass.start_value(&lattice, lambda_j_per_m);
    if floor >= BIG / 2.0 {
        return None;
    }
    let grid = BinnedGrid::new(problem, &lattice, bins);
    let mut slack = (BINNED_SLACK * lambda_j_per_m.abs() * lattice.x_total).max(1.0)
        * 2f64.powi(doublings as i32);
    let mut rounds = 0;
    loop {
        rounds += 1;
        // Every state dropped has a Lagrangian plus cost to go above the bound, so no
        // completion of it beats a path found; and every path found is within the
        // bound (at the last stage the cost to go is the last step's own). With none
        // found, the slack doubles.
        if let Some((l, path)) = grid.search(&lattice, &pass, lambda_j_per_m, floor + slack) {
            return Some(BinnedSolution {
                solution: lattice.solution(path),
                lagrangian_gap_j: l - floor,
                rounds,
                doublings: doublings + rounds - 1,
            });
        }
        if doublings + rounds >= BINNED_MAX_ROUNDS {
            return None;
        }
        slack *= 2.0;
    }
}

/// Slack of [`solve_binned`]'s first round, as a fraction of `λ·X`.
const BINNED_SLACK: f64 = 0.01;

/// Most rounds of [`solve_binned`] (the slack doubles each round).
const BINNED_MAX_ROUNDS: usize = 6;

/// Most states (stages × speeds × bins) of [`solve_binned`]: its back pointers take 4
/// bytes each, so at most 64 MB. N = 600 (2100 m at 7 m/s at Δt = 0.5 s) with
/// v_max = 20 m/s at Δv = 0.1 m/s and X/100 has 12.2 million.
pub const BINNED_MAX_STATES: usize = 16_000_000;

/// The distance bins of [`solve_binned`] and its per-stage distance window.
struct BinnedGrid {
    /// Bins `0 ..= n_b`; the last holds `X ≤ x < X + Δb`.
    n_b: usize,
    db: f64,
    d_max: f64,
    /// The least distance a path must have covered at stage `k` to still reach `X − Δb`:
    /// `X` minus what the fastest profile covers from stage `k` on.
    x_floor: Vec<f64>,
}

impl BinnedGrid {
    fn new(problem: &Problem, lattice: &Lattice, bins: usize) -> Self {
        let n_b = bins.max(1);
        let db = lattice.x_total / n_b as f64;
        let (fast, _) = problem.fastest_profile(lattice.n, lattice.dt);
        let cum = fast.cumulative_distance_m();
        let total_fast = *cum.last().unwrap_or(&0.0);
        Self {
            n_b,
            db,
            d_max: problem.vehicle.max_decel_mps2,
            x_floor: cum
                .iter()
                .map(|&c| lattice.x_total - db - (total_fast - c))
                .collect(),
        }
    }

    /// One forward pass keeping the states whose Lagrangian plus the relaxed cost to go
    /// is at most `bound`: the least Lagrangian of a path at rest within `Δb` of `X`, and
    /// the path.
    fn search(
        &self,
        lattice: &Lattice,
        pass: &Pass,
        lambda: f64,
        bound: f64,
    ) -> Option<(f64, Vec<f64>)> {
        let (n, x_total) = (lattice.n, lattice.x_total);
        let (n_b, db) = (self.n_b, self.db);
        let inv_db = 1.0 / db;
        let w_b = n_b + 1;
        let states = lattice.width() * w_b;
        // Labels (L, x) of the current and next stage and, per stage, the state each
        // came from.
        let mut cur_l = vec![BIG; states];
        let mut cur_x = vec![0.0; states];
        let mut next_l = vec![BIG; states];
        let mut next_x = vec![0.0; states];
        let mut back = vec![u32::MAX; (n + 1) * states];
        // A path must end short of this distance (the last bin's upper edge).
        let x_end = x_total + db;
        for &(j, c, d) in &lattice.first {
            if j > lattice.cap[1] || d >= x_end {
                continue;
            }
            let s = j * w_b + ((d * inv_db) as usize).min(n_b);
            let l = c - lambda * d;
            if l < cur_l[s] {
                (cur_l[s], cur_x[s]) = (l, d);
                back[states + s] = 0;
            }
        }
        let mut live = Vec::with_capacity(w_b);
        let (mut live_l, mut live_x) = (Vec::with_capacity(w_b), Vec::with_capacity(w_b));
        for k in 1..n {
            next_l.fill(BIG);
            // Whether any label of stage k + 1 is written: with none, no path is within
            // the bound, and the round ends here.
            let mut written = false;
            // The last stage's labels are all kept (the end is picked from them).
            let last = k + 1 == n;
            let back_next = &mut back[(k + 1) * states..(k + 2) * states];
            for i in 0..=lattice.cap[k] {
                let row = i * w_b..(i + 1) * w_b;
                let (row_l, row_x) = (&cur_l[row.clone()], &cur_x[row]);
                // The bins holding a path that can still reach X − Δb, can still stop
                // short of X + Δb (braking at d_max covers at least v²/2d_max), and
                // whose Lagrangian with the relaxed cost to go is within the bound.
                let v = lattice.speeds[i];
                let x_hi = x_end - 0.5 * v * v / self.d_max;
                let l_hi = bound - pass.value(lattice, k, i);
                // The live bins, and their labels side by side so that the loop below
                // reads them in order.
                live.clear();
                live_l.clear();
                live_x.clear();
                for (b, (&l, &x)) in row_l.iter().zip(row_x).enumerate() {
                    if l <= l_hi && x >= self.x_floor[k] && x <= x_hi {
                        live.push(b);
                        live_l.push(l);
                        live_x.push(x);
                    }
                }
                if live.is_empty() {
                    continue;
                }
                // A label the next stage's bound test drops (`L > bound − V_{k+1}(v_j)`,
                // the test above one stage on) is not written: the least label of a bin
                // is the same whenever it passes that test, and one that fails it is
                // never read. Every label of the live row is at least `live_min`, and
                // float addition keeps order, so a transition with `live_min + cost`
                // over the bound writes none.
                let live_min = live_l.iter().copied().fold(BIG, f64::min);
                for (j, c, d) in lattice.row(k, i) {
                    let cost = c - lambda * d;
                    let l_next = if last {
                        f64::INFINITY
                    } else {
                        bound - pass.value(lattice, k + 1, j)
                    };
                    if live_min + cost > l_next {
                        continue;
                    }
                    let row = j * w_b..(j + 1) * w_b;
                    let (to_l, to_x) = (&mut next_l[row.clone()], &mut next_x[row.clone()]);
                    let to_back = &mut back_next[row];
                    for ((&l, &x), &b) in live_l.iter().zip(&live_x).zip(&live) {
                        let x2 = x + d;
                        if x2 >= x_end {
                            break;
                        }
                        let l2 = l + cost;
                        if l2 > l_next {
                            continue;
                        }
                        // Clamped in i64, the bin is the same as `as usize` then
                        // `min(n_b)` would give for any value (x2 ≥ 0 here anyway), and
                        // the signed conversion is the cheaper one.
                        let bin = ((x2 * inv_db) as i64).clamp(0, n_b as i64) as usize;
                        if l2 < to_l[bin] {
                            (to_l[bin], to_x[bin]) = (l2, x2);
                            to_back[bin] = (i * w_b + b) as u32;
                            written = true;
                        }
                    }
                }
            }
            if !written {
                return None;
            }
            std::mem::swap(&mut cur_l, &mut next_l);
            std::mem::swap(&mut cur_x, &mut next_x);
        }
        // At rest at the last stage (speed index 0: states 0 ..= n_b), within Δb of X.
        let end = (0..w_b)
            .filter(|&b| cur_l[b] < BIG && (cur_x[b] - x_total).abs() <= db)
            .min_by(|&a, &b| cur_l[a].total_cmp(&cur_l[b]))?;
        let mut path = vec![0.0; n + 1];
        path[0] = lattice.v0;
        let mut s = end;
        for k in (1..=n).rev() {
            path[k] = lattice.speeds[s / w_b];
            s = back[k * states + s] as usize;
        }
        Some((cur_l[end], path))
    }
}

/// A solution of [`solve_binned`].
#[derive(Debug, Clone)]
pub struct BinnedSolution {
    /// The path, on the problem's grid.
    pub solution: DpSolution,
    /// Its Lagrangian `E − λ·x` above the relaxation's optimum at the same `λ`, J.
    pub lagrangian_gap_j: f64,
    /// Forward passes run (each with twice the slack of the last).
    pub rounds: usize,
    /// Doublings of the first slack at the round that found the path (the round of
    /// [`solve_binned`], counted from 0; its `rounds − 1`).
    pub doublings: usize,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::Powertrain;
    use crate::problem::Request;
    use crate::Vehicle;

    /// Vehicle 1 on `map`, `x` m at `v` m/s on `n` steps.
    fn problem_on(map: &str, x: f64, v: f64, n: usize) -> Problem {
        let car = Vehicle::load("type1").unwrap();
        let pt = Powertrain::load(map, &car.motor).unwrap();
        Problem::new(car, pt, Request::stop_to_stop(x, v).with_steps(n)).unwrap()
    }

    /// The backward stage compiled for the CPU's vector extensions (AVX2, AVX-512)
    /// gives the same bits as the portable build, on a stage with unreachable values,
    /// landings on the last node and windows that cut the rows.
    #[test]
    fn a_stage_relaxed_with_the_cpus_vector_extensions_gives_the_portable_bits() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut written = 0;
        for case in 0..40 {
            let (n_v, n_x) = (rng.random_range(2..30), rng.random_range(3..140));
            let dx = rng.random_range(0.5..4.0);
            let next: Vec<f64> = (0..(n_v + 1) * n_x)
                .map(|_| {
                    if rng.random_range(0.0..1.0) < 0.1 {
                        BIG
                    } else {
                        rng.random_range(0.0..5e5)
                    }
                })
                .collect();
            let table: Vec<Vec<(usize, f64, f64)>> = (0..=n_v)
                .map(|_| {
                    (0..rng.random_range(0..12))
                        .map(|_| {
                            let j = rng.random_range(0..=n_v);
                            // Every fourth lands on whole nodes.
                            let dist = if rng.random_range(0..4) == 0 {
                                rng.random_range(0..n_x) as f64 * dx
                            } else {
                                rng.random_range(0.0..n_x as f64 * dx)
                            };
                            (j, rng.random_range(-1e3..1e5), dist)
                        })
                        .collect()
                })
                .collect();
            let lo = rng.random_range(0..n_x);
            let stage = Stage {
                next: &next,
                table: &table,
                rows: rng.random_range(1..=n_v + 1),
                cap_next: rng.random_range(0..=n_v),
                n_x,
                dx,
                window: (lo, rng.random_range(lo..=n_x)),
            };
            let mut dispatched = vec![BIG; (n_v + 1) * n_x];
            let mut portable = dispatched.clone();
            stage.relax(&mut dispatched);
            stage.relax_portable(&mut portable);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&dispatched), bits(&portable), "case {case}");
            written += portable.iter().filter(|&&v| v < BIG).count();
        }
        // The cases compare real minima, not untouched rows.
        assert!(written > 1000, "{written} values written");
    }

    fn problem(x: f64, v: f64, n: usize) -> Problem {
        problem_on("type5", x, v, n)
    }

    /// The relaxed DP's path minimizes `E − λ·D` over every grid path, at the multiplier
    /// it returns: checked against all paths of a 6-step problem on a 1 m/s grid (every
    /// sequence of grid speeds from rest to rest within the transitions). Its two paths
    /// bracket the distance, and the under path is within the bracket's width of the
    /// same minimum.
    #[test]
    fn relaxed_dp_path_minimizes_the_lagrangian_over_all_grid_paths() {
        let p = problem_on("type2", 15.0, 2.5, 6);
        let sol = solve_relaxed(&p, 1.0).expect("a path");
        let lambda = sol.multiplier_j_per_m;
        assert!(lambda > 0.0 && sol.passes <= RELAXED_MAX_PASSES);
        assert!(
            sol.over.distance_error_m >= -1e-9,
            "{}",
            sol.over.distance_error_m
        );
        let under = sol.under.as_ref().expect("a path short of X");
        assert!(under.distance_error_m < 0.0);
        let model = EnergyModel {
            penalty: Default::default(),
            ..p.energy_model()
        };
        let speeds: Vec<f64> = (0..=20).map(f64::from).collect();
        // Depth-first over all grid paths of 6 steps that end at rest.
        let mut best = f64::INFINITY;
        let mut stack = vec![(0usize, 0usize, 0.0f64)];
        while let Some((k, i, acc)) = stack.pop() {
            if k == 6 {
                if i == 0 {
                    best = best.min(acc);
                }
                continue;
            }
            for (j, c, d) in transitions(&p, &model, &speeds, p.dt_s, speeds[i]) {
                stack.push((k + 1, j, acc + c - lambda * d));
            }
        }
        let lagrangian = |s: &DpSolution| s.energy_j - lambda * (s.distance_error_m + 15.0);
        let found = lagrangian(&sol.over);
        assert!(best.is_finite());
        assert!(
            (found - best).abs() <= 1e-9 * best.abs().max(1.0),
            "over path {found} J, best grid path {best} J"
        );
        // The bracket is RELAXED_LAMBDA_TOL wide, so the under path is within it too.
        let slack = RELAXED_LAMBDA_TOL * lambda * 30.0;
        assert!(
            lagrangian(under) <= best + slack,
            "{} > {best}",
            lagrangian(under)
        );
        assert_eq!(sol.over.profile.speeds_mps.len(), 7);
        assert_eq!(sol.over.profile.speeds_mps[6], 0.0);
    }

    /// Asked to stop, the relaxed DP stops: before its first pass it returns nothing;
    /// stopped in the bisection, the bracket found so far, marked incomplete, whose over
    /// path still covers `X`; never asked, the whole search (`complete`). Each answer is
    /// asked for once per pass, plus once before the lattice is built.
    #[test]
    fn relaxed_dp_stops_when_asked() {
        let p = problem(350.0, 7.0, 100);
        let whole = solve_relaxed(&p, 0.5).expect("a path");
        assert!(
            whole.complete && whole.passes > 4,
            "{} passes",
            whole.passes
        );
        assert!(solve_relaxed_until(&p, 0.5, &mut || true).is_none());
        for allowed in [3, 5] {
            let mut asked = 0;
            let stop = &mut || {
                asked += 1;
                asked > allowed + 1
            };
            let Some(cut) = solve_relaxed_until(&p, 0.5, stop) else {
                // Three passes need not have found a path over X.
                assert_eq!(allowed, 3);
                continue;
            };
            assert!(!cut.complete);
            assert_eq!(cut.passes, allowed);
            assert!(cut.over.distance_error_m >= -1e-9);
            assert!(cut.multiplier_j_per_m >= whole.multiplier_j_per_m * (1.0 - 1e-12));
        }
        let mut asked = 0;
        let never = solve_relaxed_until(&p, 0.5, &mut || {
            asked += 1;
            false
        })
        .expect("a path");
        assert_eq!(asked, never.passes + 1);
        assert_eq!(never.over.profile.speeds_mps, whole.over.profile.speeds_mps);
    }

    /// Asked to stop, the DP over speed × distance gives up (`None`) at the next stage;
    /// never asked, it returns what [`solve`] does, in a reused workspace too (the table
    /// is written stage by stage, last stage first).
    #[test]
    fn dp_gives_up_when_asked_and_not_otherwise() {
        let p = problem(350.0, 7.0, 50);
        let settings = DpSettings::coarse(&p);
        let whole = solve(&p, &settings).expect("a path");
        let mut ws = DpWorkspace::default();
        let mut asked = 0;
        let stop = &mut || {
            asked += 1;
            asked > 10
        };
        assert!(solve_with_until(&p, &settings, &mut ws, stop).is_none());
        assert_eq!(asked, 11);
        // The same workspace, after a larger problem and the stopped one.
        let larger = problem(700.0, 7.0, 80);
        solve_with(&larger, &DpSettings::coarse(&larger), &mut ws).expect("a path");
        let again = solve_with_until(&p, &settings, &mut ws, &mut || false).expect("a path");
        assert_eq!(again.profile.speeds_mps, whole.profile.speeds_mps);
        assert_eq!(again.energy_j, whole.energy_j);
    }

    /// The binned DP reaches the distance where the relaxation cannot: on a 6-step
    /// problem whose relaxed paths bracket `X` (one short, one long), with bins finer
    /// than the grid's distance quantum (½·Δv·Δt = 0.5 m) it is exact, and its path is
    /// the least-energy grid path of all that cover exactly `X` (checked against every
    /// grid path).
    #[test]
    fn binned_dp_finds_the_least_energy_grid_path_at_the_distance() {
        let p = problem_on("type2", 15.0, 2.5, 6);
        let relaxed = solve_relaxed(&p, 1.0).expect("a path");
        let under = relaxed.under.as_ref().expect("a path short of X");
        assert!(relaxed.over.distance_error_m > 0.25 && under.distance_error_m < -0.25);
        let lambda = relaxed.multiplier_j_per_m;
        let sol = solve_binned(&p, 1.0, 100, lambda).expect("a path");
        let model = EnergyModel {
            penalty: Default::default(),
            ..p.energy_model()
        };
        let speeds: Vec<f64> = (0..=20).map(f64::from).collect();
        let mut best = f64::INFINITY;
        let mut stack = vec![(0usize, 0usize, 0.0f64, 0.0f64)];
        while let Some((k, i, e, x)) = stack.pop() {
            if k == 6 {
                if i == 0 && (x - 15.0).abs() < 1e-9 {
                    best = best.min(e);
                }
                continue;
            }
            for (j, c, d) in transitions(&p, &model, &speeds, p.dt_s, speeds[i]) {
                stack.push((k + 1, j, e + c, x + d));
            }
        }
        assert!(best.is_finite());
        let found = &sol.solution;
        assert!(
            found.distance_error_m.abs() < 1e-9,
            "{}",
            found.distance_error_m
        );
        assert!(
            (found.energy_j - best).abs() <= 1e-9 * best,
            "binned path {} J, best grid path at X {best} J",
            found.energy_j
        );
        assert!(sol.lagrangian_gap_j >= 0.0 && sol.rounds >= 1);
        assert_eq!(found.profile.speeds_mps.len(), 7);
        assert_eq!(found.profile.speeds_mps[6], 0.0);
    }

    /// The binned DP started with some of its rounds skipped returns the same path as
    /// from the first round, whichever round it starts at, and runs the rounds left.
    #[test]
    fn binned_dp_started_at_a_larger_slack_returns_the_same_path() {
        let p = problem(2100.0, 10.0, 100);
        let relaxed = solve_relaxed(&p, RELAXED_SPEED_STEP_MPS).expect("a path");
        let lambda = relaxed.multiplier_j_per_m;
        for bins in [50, 100] {
            let from_start =
                solve_binned(&p, RELAXED_SPEED_STEP_MPS, bins, lambda).expect("a path");
            assert_eq!(from_start.doublings, from_start.rounds - 1);
            // The case needs rounds to skip.
            assert!(
                from_start.doublings >= 1,
                "{bins} bins: {}",
                from_start.doublings
            );
            for skip in 1..=from_start.doublings + 2 {
                let late = solve_binned_from(&p, RELAXED_SPEED_STEP_MPS, bins, lambda, skip)
                    .expect("a path");
                assert_eq!(
                    late.solution.profile, from_start.solution.profile,
                    "{bins} bins, skip {skip}"
                );
                assert_eq!(late.doublings, skip.max(from_start.doublings));
                assert_eq!(late.rounds, from_start.doublings.saturating_sub(skip) + 1);
            }
        }
        assert!(
            solve_binned_from(&p, RELAXED_SPEED_STEP_MPS, 50, lambda, BINNED_MAX_ROUNDS).is_none()
        );
    }

    /// The pruning by the relaxed cost to go never makes the binned DP's answer worse:
    /// on a 2100 m problem where no path survives the first round's slack (so the slack
    /// doubles), its Lagrangian is at most that of the search that keeps every state.
    #[test]
    fn binned_dp_pruning_keeps_the_unpruned_answer() {
        let p = problem(2100.0, 10.0, 100);
        let relaxed = solve_relaxed(&p, RELAXED_SPEED_STEP_MPS).expect("a path");
        let lambda = relaxed.multiplier_j_per_m;
        let sol = solve_binned(&p, RELAXED_SPEED_STEP_MPS, 50, lambda).expect("a path");
        assert!(sol.rounds >= 2, "{} rounds", sol.rounds);
        let lattice = Lattice::new(&p, RELAXED_SPEED_STEP_MPS);
        let mut pass = Pass::new(&lattice);
        pass.backward(&lattice, lambda);
        let floor = pass.start_value(&lattice, lambda);
        let grid = BinnedGrid::new(&p, &lattice, 50);
        let (full, _) = grid.search(&lattice, &pass, lambda, BIG).expect("a path");
        let pruned = floor + sol.lagrangian_gap_j;
        assert!(
            pruned <= full + 1e-9 * full.abs(),
            "pruned {pruned} J, unpruned {full} J"
        );
        let d = &sol.solution;
        assert!(
            d.distance_error_m.abs() <= 2100.0 / 50.0,
            "{}",
            d.distance_error_m
        );
        let x = d.distance_error_m + 2100.0;
        let l = d.energy_j - lambda * x;
        assert!((l - pruned).abs() <= 1e-6 * l.abs(), "{l} vs {pruned}");
    }

    /// The binned DP declines a problem whose states would exceed its cap (20 km at
    /// 10 m/s on 1000 steps at X/100: 1000 × 201 × 101 = 20.3 million), rather than
    /// allocate 81 MB of back pointers.
    #[test]
    fn binned_dp_declines_problems_over_its_state_cap() {
        let p = problem(20_000.0, 10.0, 1000);
        let speeds = (p.v_max_mps / RELAXED_SPEED_STEP_MPS).ceil() as usize + 1;
        assert!(p.n_steps * speeds * 101 > BINNED_MAX_STATES);
        assert!(solve_binned(&p, RELAXED_SPEED_STEP_MPS, 100, 300.0).is_none());
    }

    /// The glide-resolving grid seeds only problems whose steps let coasting lose a speed
    /// step, and at most [`GLIDE_MAX_STAGES`] of them: 2100 m at N = 100 (3 s steps) and
    /// 700 m (1 s) yes; 350 m at N = 100 (0.5 s steps) and 2100 m at N = 300 (1 s steps,
    /// too many of them) no.
    #[test]
    fn glide_resolving_grid_needs_long_steps_and_few_of_them() {
        for (x, n, seeded) in [
            (2100.0, 100, true),
            (700.0, 100, true),
            (350.0, 100, false),
            (2100.0, 300, false),
        ] {
            let p = problem(x, 7.0, n);
            let s = DpSettings::glide_resolving(&p);
            assert_eq!(s.is_some(), seeded, "{x} m, N = {n}");
            let drop = 7.0 - p.coast_next(7.0, p.dt_s);
            assert_eq!(drop >= GLIDE_SPEED_STEP_MPS, seeded || n > GLIDE_MAX_STAGES);
            if let Some(s) = s {
                assert_eq!(s.stages, n);
                assert_eq!(s.speed_step_mps, GLIDE_SPEED_STEP_MPS);
                assert!(solve(&p, &s).is_some_and(|sol| sol.distance_error_m.abs() < 10.0));
            }
        }
    }
}
