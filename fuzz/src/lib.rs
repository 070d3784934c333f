//! The checks behind the fuzz targets, one function per target, shared by the libFuzzer
//! binaries in `fuzz_targets/` and by the main crate's `tests/fuzz_corpus.rs`, which
//! replays the committed corpus and crashers through them with plain `cargo test`.
//!
//! Each check must not panic on any input; where the input is accepted it also checks
//! what an accepted input promises (a decoded message re-encodes to a payload that
//! decodes to the same bytes; a loaded map evaluates to finite values; a loaded vehicle
//! validates). Hangs and unbounded allocation are caught by libFuzzer's `-timeout` and
//! `-rss_limit_mb`/`-malloc_limit_mb` (set in `scripts/fuzz`).
//!
//! To add a target: a function here, a three-line file in `fuzz_targets/`, a `[[bin]]`
//! in `Cargo.toml`, a seed directory `corpus/<name>/`, and its name in [`TARGETS`].

use serde::{de::DeserializeOwned, Serialize};
use speed_advisor::map::EfficiencyMap;
use speed_advisor::msgs::{self, decode_cdr, encode_cdr};
use speed_advisor::params::RosArgs;
use speed_advisor::settings::NodeSettings;
use speed_advisor::Vehicle;

/// A target's check: panics on a failure.
pub type Check = fn(&[u8]);

/// Every target by name, with its check (the corpus test iterates this).
pub const TARGETS: &[(&str, Check)] = &[
    ("cdr_stop_target", cdr_stop_target),
    ("cdr_vehicle_state", cdr_vehicle_state),
    ("cdr_odometry", cdr_odometry),
    ("cdr_clock", cdr_clock),
    ("params_file", params_file),
    ("map_csv", map_csv),
    ("vehicle_yaml", vehicle_yaml),
];

/// Decodes; if accepted, re-encodes and checks the round trip is a fixed point.
fn cdr_round_trip<T: DeserializeOwned + Serialize>(data: &[u8]) -> Option<T> {
    let msg = decode_cdr::<T>(data).ok()?;
    let again = encode_cdr(&msg).expect("a decoded message encodes");
    let back = decode_cdr::<T>(&again).expect("an encoded message decodes");
    assert_eq!(
        encode_cdr(&back).expect("encodes"),
        again,
        "re-encoding is not a fixed point"
    );
    Some(msg)
}

/// `speed_advisor_msgs/StopTarget` from CDR, then the advisor's view of it.
pub fn cdr_stop_target(data: &[u8]) {
    if let Some(m) = cdr_round_trip::<msgs::StopTarget>(data) {
        let _ = m.to_advisor();
    }
}

/// `speed_advisor_msgs/VehicleState` from CDR, then the advisor's view of it.
pub fn cdr_vehicle_state(data: &[u8]) {
    if let Some(m) = cdr_round_trip::<msgs::VehicleState>(data) {
        let _ = m.to_advisor();
    }
}

/// `nav_msgs/Odometry` from CDR, fed twice through the odometry tracker.
pub fn cdr_odometry(data: &[u8]) {
    if let Some(m) = cdr_round_trip::<msgs::Odometry>(data) {
        let mut tracker = msgs::OdometryTracker::default();
        let _ = tracker.to_advisor(&m);
        let s = tracker.to_advisor(&m);
        assert!(
            s.odometer_m.is_finite() && s.odometer_m >= 0.0,
            "odometer {}",
            s.odometer_m
        );
    }
}

/// `rosgraph_msgs/Clock` from CDR.
pub fn cdr_clock(data: &[u8]) {
    if let Some(m) = cdr_round_trip::<msgs::Clock>(data) {
        let _ = m.clock.as_secs_f64();
    }
}

/// A ROS 2 parameters file, merged and turned into the node's settings. Input after a
/// NUL byte is also split at NULs into `--ros-args` arguments.
pub fn params_file(data: &[u8]) {
    let (file, args) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &[][..]),
    };
    let Ok(text) = std::str::from_utf8(file) else {
        return;
    };
    let args: Vec<String> = args
        .split(|&b| b == 0)
        .filter(|a| !a.is_empty())
        .map(|a| String::from_utf8_lossy(a).into_owned())
        .collect();
    let Ok(mut ros) = RosArgs::parse(&args) else {
        return;
    };
    let node = ros
        .node_name
        .clone()
        .unwrap_or_else(|| "speed_advisor".into());
    if ros.merge_file(text, "fuzz.yaml", &node, true).is_err() {
        return;
    }
    if let Ok(s) = NodeSettings::from_args(&ros) {
        let _ = s.resolved(&s.stop_target_topic);
    }
}

/// A measured efficiency map as CSV; an accepted map evaluates to finite values
/// everywhere, inside and outside its grid.
pub fn map_csv(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let motor = Vehicle::load("type1").expect("preset").motor;
    let Ok(map) = EfficiencyMap::from_csv(text, "fuzz.csv", &motor) else {
        return;
    };
    let (w, t) = (map.omega_max(), map.torque_max());
    for (fw, ft) in [
        (0.0, 0.0),
        (0.5, 0.5),
        (1.0, -1.0),
        (2.0, 3.0),
        (-1.0, 0.25),
    ] {
        let e = map.eval(fw * w, ft * t);
        assert!(
            e.eta.is_finite() && e.d_omega.is_finite() && e.d_torque.is_finite(),
            "eval({}, {}) = {e:?}",
            fw * w,
            ft * t
        );
    }
}

/// A vehicle preset file (YAML); an accepted vehicle validates and has a finite top
/// speed.
pub fn vehicle_yaml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(v) = Vehicle::from_yaml(text, "fuzz.yaml") {
        assert!(v.validate().is_ok());
        assert!(v.top_speed_mps().is_finite());
    }
}
