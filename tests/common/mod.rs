//! Shared helpers for the integration tests.
#![allow(dead_code)]

use speed_advisor::map::Powertrain;
use speed_advisor::problem::{Problem, Request};
use speed_advisor::Vehicle;

/// Every map preset the planner must handle.
pub const MAPS: &[&str] = speed_advisor::map::MAP_PRESETS;
/// Both vehicle presets.
pub const VEHICLES: &[&str] = &["type1", "type2"];

/// A stop-to-stop problem on `n` steps.
pub fn problem(vehicle: &str, map: &str, distance_m: f64, avg_speed_mps: f64, n: usize) -> Problem {
    let car = Vehicle::load(vehicle).unwrap();
    let pt = Powertrain::load(map, &car.motor).unwrap();
    Problem::new(
        car,
        pt,
        Request::stop_to_stop(distance_m, avg_speed_mps).with_steps(n),
    )
    .unwrap()
}
