//! The `.msg` files of the interface package and the Rust mirror types agree field for
//! field, and the Rust types encode to the ROS 2 CDR layout.

use speed_advisor::msgs::*;
use std::path::Path;

/// Parses a `.msg` file: `(type, name)` of every field, skipping comments and constants.
fn parse(path: &Path) -> Vec<(String, String)> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .map(|l| l.split('#').next().unwrap().trim())
        .filter(|l| !l.is_empty() && !l.contains('='))
        .map(|l| {
            let mut it = l.split_whitespace();
            let (ty, name) = (
                it.next().unwrap(),
                it.next().unwrap_or_else(|| panic!("no field name: {l}")),
            );
            assert!(it.next().is_none(), "default values are not used: {l}");
            (ty.to_string(), name.to_string())
        })
        .collect()
}

fn check<T: RosMessage>() {
    let short = T::NAME.rsplit('/').next().unwrap();
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("msg/msg")
        .join(format!("{short}.msg"));
    let parsed = parse(&path);
    let ours: Vec<(String, String)> = T::FIELDS
        .iter()
        .map(|(t, n)| (t.to_string(), n.to_string()))
        .collect();
    assert_eq!(parsed, ours, "{} and its Rust mirror differ", T::NAME);
}

#[test]
fn msg_files_and_rust_types_agree() {
    check::<StopTarget>();
    check::<VehicleState>();
    check::<SpeedProfile>();
    check::<EnergyPrediction>();
    // Every .msg file of the package is covered, and listed in CMakeLists.txt.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("msg");
    let cmake = std::fs::read_to_string(dir.join("CMakeLists.txt")).unwrap();
    let mut files: Vec<String> = std::fs::read_dir(dir.join("msg"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(
        files,
        [
            "EnergyPrediction.msg",
            "SpeedProfile.msg",
            "StopTarget.msg",
            "VehicleState.msg"
        ]
    );
    for f in &files {
        assert!(
            cmake.contains(&format!("\"msg/{f}\"")),
            "{f} missing from CMakeLists.txt"
        );
    }
}

#[test]
fn cdr_layout_is_the_ros2_wire_layout() {
    let msg = VehicleState {
        header: Header {
            stamp: Time { sec: 3, nanosec: 5 },
            frame_id: "base".into(),
        },
        speed_mps: 1.5,
        accel_mps2: -0.25,
        odometer_m: 100.0,
    };
    let bytes = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&msg).unwrap();
    // sec, nanosec, string length 5 incl. NUL, "base\0" (17 bytes), 7 bytes of padding
    // so that the float64s start at 24 (XCDR1 aligns them to 8), then 3 f64.
    let mut want = Vec::new();
    want.extend_from_slice(&3i32.to_le_bytes());
    want.extend_from_slice(&5u32.to_le_bytes());
    want.extend_from_slice(&5u32.to_le_bytes());
    want.extend_from_slice(b"base\0");
    want.extend_from_slice(&[0; 7]);
    for x in [1.5f64, -0.25, 100.0] {
        want.extend_from_slice(&x.to_le_bytes());
    }
    assert_eq!(bytes, want);
    let (back, _) =
        cdr_encoding::from_bytes::<VehicleState, byteorder::LittleEndian>(&bytes).unwrap();
    assert_eq!(back, msg);
    // A profile with arrays round-trips too.
    let p = SpeedProfile {
        speeds_mps: vec![1.0, 2.0],
        distances_to_go_m: vec![3.0, 0.0],
        status: "OPTIMAL".into(),
        ..Default::default()
    };
    let bytes = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&p).unwrap();
    let (back, _) =
        cdr_encoding::from_bytes::<SpeedProfile, byteorder::LittleEndian>(&bytes).unwrap();
    assert_eq!(back, p);
}
