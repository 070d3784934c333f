//! speed-advisor: energy-optimal stop-to-stop speed profiles for electric vehicles.
pub mod cycle;
pub mod dp;
pub mod energy;
pub mod map;
pub mod planner;
pub mod problem;
pub mod profile;
pub mod report;
pub mod sqp;
pub mod study;
pub mod typical;
pub mod vehicle;

pub use profile::SpeedProfile;
pub use vehicle::Vehicle;
