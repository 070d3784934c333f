//! speed-advisor: energy-optimal stop-to-stop speed profiles for electric vehicles.
pub mod cycle;
pub mod map;
pub mod profile;
pub mod typical;
pub mod vehicle;

pub use profile::SpeedProfile;
pub use vehicle::Vehicle;
