//! speed-advisor: energy-optimal stop-to-stop speed profiles for electric vehicles.
pub mod map;
pub mod profile;
pub mod vehicle;

pub use vehicle::Vehicle;
pub use profile::SpeedProfile;
