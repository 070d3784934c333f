//! Message definitions for the `ros2msg` schemas of MCAP files and the
//! `message_definitions` table of sqlite3 bags: the project's own types (from `msg/`) and
//! the standard types the advisor reads or writes.
//!
//! A definition is the type's `.msg` text, then each type it depends on, once,
//! depth-first: a line of 80 `=`, `MSG: pkg/Type`, that type's text (the rosbag2 and
//! rosbags format).

/// `.msg` texts (fields only) by full name `pkg/msg/Type`.
const TEXTS: &[(&str, &str)] = &[
    ("builtin_interfaces/msg/Time", "int32 sec\nuint32 nanosec\n"),
    (
        "std_msgs/msg/Header",
        "builtin_interfaces/Time stamp\nstring frame_id\n",
    ),
    ("std_msgs/msg/Float64", "float64 data\n"),
    ("rosgraph_msgs/msg/Clock", "builtin_interfaces/Time clock\n"),
    ("geometry_msgs/msg/Point", "float64 x\nfloat64 y\nfloat64 z\n"),
    ("geometry_msgs/msg/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
    (
        "geometry_msgs/msg/Quaternion",
        "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
    ),
    (
        "geometry_msgs/msg/Pose",
        "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    ),
    (
        "geometry_msgs/msg/PoseWithCovariance",
        "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
    ),
    (
        "geometry_msgs/msg/Twist",
        "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    ),
    (
        "geometry_msgs/msg/TwistWithCovariance",
        "geometry_msgs/Twist twist\nfloat64[36] covariance\n",
    ),
    (
        "nav_msgs/msg/Odometry",
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    ),
    ("diagnostic_msgs/msg/KeyValue", "string key\nstring value\n"),
    (
        "diagnostic_msgs/msg/DiagnosticStatus",
        "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\nbyte level\nstring name\nstring message\nstring hardware_id\ndiagnostic_msgs/KeyValue[] values\n",
    ),
    (
        "diagnostic_msgs/msg/DiagnosticArray",
        "std_msgs/Header header\ndiagnostic_msgs/DiagnosticStatus[] status\n",
    ),
    (
        "speed_advisor_msgs/msg/StopTarget",
        include_str!("../../msg/msg/StopTarget.msg"),
    ),
    (
        "speed_advisor_msgs/msg/VehicleState",
        include_str!("../../msg/msg/VehicleState.msg"),
    ),
    (
        "speed_advisor_msgs/msg/SpeedProfile",
        include_str!("../../msg/msg/SpeedProfile.msg"),
    ),
    (
        "speed_advisor_msgs/msg/EnergyPrediction",
        include_str!("../../msg/msg/EnergyPrediction.msg"),
    ),
];

/// `pkg/Type` or `pkg/msg/Type` as `pkg/msg/Type`.
pub fn full_name(type_name: &str) -> String {
    match type_name.split('/').collect::<Vec<_>>().as_slice() {
        [pkg, ty] => format!("{pkg}/msg/{ty}"),
        _ => type_name.to_string(),
    }
}

fn short_name(full: &str) -> String {
    full.replacen("/msg/", "/", 1)
}

/// The `.msg` text without comments and blank lines.
fn fields_only(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        if !line.is_empty() {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

fn text_of(full: &str) -> Option<String> {
    TEXTS
        .iter()
        .find(|(n, _)| *n == full)
        .map(|(_, t)| fields_only(t))
}

/// The complex types a `.msg` text refers to, as full names, in order.
fn dependencies(pkg: &str, text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in text.lines() {
        let Some(ty) = line.split_whitespace().next() else {
            continue;
        };
        let base = ty.split('[').next().unwrap_or(ty);
        let base = base.split("<=").next().unwrap_or(base);
        let full = if base == "Header" {
            "std_msgs/msg/Header".to_string()
        } else if base.contains('/') {
            full_name(base)
        } else if base.chars().next().is_some_and(char::is_uppercase) {
            format!("{pkg}/msg/{base}")
        } else {
            continue; // a primitive
        };
        if !out.contains(&full) {
            out.push(full);
        }
    }
    out
}

/// The definition of a known type (`pkg/Type` or `pkg/msg/Type`) with its dependencies,
/// or `None` for a type this project does not know.
pub fn definition(type_name: &str) -> Option<String> {
    let full = full_name(type_name);
    let mut out = text_of(&full)?;
    let mut seen = vec![full.clone()];
    fn visit(full: &str, seen: &mut Vec<String>, out: &mut String) -> Option<()> {
        let pkg = full.split('/').next().unwrap_or("");
        let text = text_of(full)?;
        for dep in dependencies(pkg, &text) {
            if seen.contains(&dep) {
                continue;
            }
            seen.push(dep.clone());
            let dep_text = text_of(&dep)?;
            out.push_str(&"=".repeat(80));
            out.push_str("\nMSG: ");
            out.push_str(&short_name(&dep));
            out.push('\n');
            out.push_str(&dep_text);
            visit(&dep, seen, out)?;
        }
        Some(())
    }
    visit(&full, &mut seen, &mut out)?;
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odometry_definition_matches_the_rosbag2_layout() {
        // The text rosbags 0.11 generates for nav_msgs/msg/Odometry (Jazzy).
        let want = "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n================================================================================\nMSG: geometry_msgs/PoseWithCovariance\ngeometry_msgs/Pose pose\nfloat64[36] covariance\n================================================================================\nMSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n================================================================================\nMSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n================================================================================\nMSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n================================================================================\nMSG: geometry_msgs/TwistWithCovariance\ngeometry_msgs/Twist twist\nfloat64[36] covariance\n================================================================================\nMSG: geometry_msgs/Twist\ngeometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n================================================================================\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";
        assert_eq!(definition("nav_msgs/msg/Odometry").unwrap(), want);
        assert_eq!(definition("nav_msgs/Odometry").unwrap(), want);
    }

    #[test]
    fn own_types_have_definitions_and_unknown_types_none() {
        let d = definition("speed_advisor_msgs/msg/SpeedProfile").unwrap();
        assert!(
            d.starts_with("std_msgs/Header header\nuint32 stop_id\n"),
            "{d}"
        );
        assert!(d.contains("MSG: builtin_interfaces/Time\n"), "{d}");
        assert!(!d.contains('#'));
        let s = definition("speed_advisor_msgs/msg/StopTarget").unwrap();
        assert_eq!(s.matches("MSG: builtin_interfaces/Time").count(), 1, "{s}");
        assert!(definition("sensor_msgs/msg/Imu").is_none());
        let diag = definition("diagnostic_msgs/msg/DiagnosticArray").unwrap();
        assert!(diag.contains("byte OK=0\n") && diag.contains("MSG: diagnostic_msgs/KeyValue"));
    }
}
