//! speed-advisor: energy-optimal stop-to-stop speed profiles for electric vehicles
//! (Ahmadi & Bauer, EVS33, 2020).
//!
//! The planning core solves the discretized problem of eq. 12,
//!
//! ```text
//! min_v  Σ_n max( (1 + p·w_n)·E_n(v)/η(ω_n, T_n),  η(ω_n, T_n)·E_n(v) )     (eq. 8–11)
//! s.t.   Σ_n ½(v_n + v_{n+1})·Δt = X,   N·Δt = X / v_avg,   v_0 given,   v_N = 0
//!        0 ≤ v_n ≤ v_max,   −d_max ≤ (v_{n+1} − v_n)/Δt ≤ a_max,   motor envelope
//! ```
//!
//! with [`energy`] the single source of truth for every energy, [`dp`] the global
//! initializer and oracle, [`sqp`] the SQP on Clarabel and [`planner`] the cold and warm
//! entry points. [`problem`] validates requests, [`typical`] builds the FTP-75 baseline,
//! [`study`] reproduces the paper's tables and [`report`] draws its figures. The planning
//! code does no I/O and reads no clock: time comes in through [`sqp::Stopwatch`].
#![warn(missing_docs)]
pub mod advisor;
pub mod bag;
pub mod cycle;
pub mod dp;
pub mod drive;
pub mod energy;
pub mod map;
pub mod msgs;
pub mod params;
pub mod planner;
pub mod problem;
pub mod profile;
pub mod qp;
pub mod replay;
pub mod report;
pub mod settings;
pub mod sim;
pub mod sqp;
pub mod study;
pub mod typical;
pub mod vehicle;

pub use profile::SpeedProfile;
pub use vehicle::Vehicle;
