//! Rust mirrors of the ROS 2 messages in `msg/` (`speed_advisor_msgs`) and of the few
//! standard messages the node uses, field for field, in `.msg` order, so that serde's
//! CDR encoding is the ROS 2 wire layout. Plain data: no DDS here.
//!
//! Each type lists its `.msg` fields in [`RosMessage::FIELDS`]; a test parses the files
//! in `msg/msg/` and checks that they and these types agree.
//!
//! [`decode_cdr`] and [`encode_cdr`] turn a serialized ROS 2 message (the 4-byte
//! encapsulation header, then the plain-CDR body) into one of these types and back, with
//! the same CDR crate ros2-client uses on the wire; rosbag payloads are the same bytes.

use crate::advisor::{self, Advice};
use byteorder::{BigEndian, LittleEndian};
use serde::{de::DeserializeOwned, Deserialize, Serialize};

/// Length of the encapsulation header in front of every serialized message.
pub const CDR_HEADER_LEN: usize = 4;

/// Trailing bytes after a message body that [`decode_cdr`] accepts as padding (some
/// writers pad the payload to a multiple of 4).
pub const CDR_MAX_PADDING: usize = 3;

/// A serialized message that could not be decoded (or a message that could not be
/// encoded).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CdrError {
    /// Fewer bytes than the encapsulation header.
    #[error(
        "{type_name}: payload of {len} bytes is shorter than the 4-byte CDR encapsulation header"
    )]
    TooShort {
        /// The message type.
        type_name: &'static str,
        /// Payload length, bytes.
        len: usize,
    },
    /// The encapsulation is not plain CDR (XCDR1): for example XCDR2 or a parameter list.
    #[error("{type_name}: encapsulation {kind:#06x} is not plain CDR (0x0000 big-endian or 0x0001 little-endian)")]
    Encapsulation {
        /// The message type.
        type_name: &'static str,
        /// The representation identifier (bytes 0–1 of the header, big-endian).
        kind: u16,
    },
    /// The body does not decode as the type: too short, a length running past the end,
    /// bad UTF-8, a bad boolean, …
    #[error("{type_name}: CDR body: {source}")]
    Body {
        /// The message type.
        type_name: &'static str,
        /// The decoder's error.
        #[source]
        source: cdr_encoding::Error,
    },
    /// More bytes follow the message than padding allows: likely another type.
    #[error(
        "{type_name}: {extra} bytes after the message (at most 3 bytes of padding are allowed)"
    )]
    TrailingBytes {
        /// The message type.
        type_name: &'static str,
        /// Bytes left over.
        extra: usize,
    },
}

fn short_type_name<T>() -> &'static str {
    let full = std::any::type_name::<T>();
    full.rsplit("::").next().unwrap_or(full)
}

/// Decodes one serialized message: the 4-byte encapsulation header (`00 01` plain CDR
/// little-endian, `00 00` big-endian; the two option bytes are ignored), then the body,
/// aligned from the byte after the header. Up to [`CDR_MAX_PADDING`] trailing bytes are
/// accepted.
///
/// Never panics, and allocates no more than the input can fill: string and sequence
/// lengths are checked against the bytes that remain before anything is reserved for
/// them (the decoder reads strings only when they fit, and grows sequences element by
/// element, failing at the first element past the end), so a sequence length of 2³² in
/// a 20-byte payload is an error, not a 32 GiB allocation.
///
/// ```
/// use speed_advisor::msgs::{decode_cdr, encode_cdr, CdrError, Float64};
/// let bytes = encode_cdr(&Float64 { data: 2.5 }).unwrap();
/// assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
/// assert_eq!(decode_cdr::<Float64>(&bytes).unwrap().data, 2.5);
/// assert!(matches!(decode_cdr::<Float64>(&bytes[..6]), Err(CdrError::Body { .. })));
/// ```
pub fn decode_cdr<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    let type_name = short_type_name::<T>();
    if bytes.len() < CDR_HEADER_LEN {
        return Err(CdrError::TooShort {
            type_name,
            len: bytes.len(),
        });
    }
    let kind = u16::from_be_bytes([bytes[0], bytes[1]]);
    let body = &bytes[CDR_HEADER_LEN..];
    let decoded = match kind {
        0x0001 => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        0x0000 => cdr_encoding::from_bytes::<T, BigEndian>(body),
        _ => return Err(CdrError::Encapsulation { type_name, kind }),
    };
    let (msg, used) = decoded.map_err(|source| CdrError::Body { type_name, source })?;
    let extra = body.len().saturating_sub(used);
    if extra > CDR_MAX_PADDING {
        return Err(CdrError::TrailingBytes { type_name, extra });
    }
    Ok(msg)
}

/// Encodes a message as plain CDR, little-endian, with its encapsulation header
/// (`00 01 00 00`): what a ROS 2 publisher sends and a rosbag stores.
pub fn encode_cdr<T: Serialize>(msg: &T) -> Result<Vec<u8>, CdrError> {
    let body = cdr_encoding::to_vec::<T, LittleEndian>(msg).map_err(|source| CdrError::Body {
        type_name: short_type_name::<T>(),
        source,
    })?;
    let mut out = Vec::with_capacity(CDR_HEADER_LEN + body.len());
    out.extend_from_slice(&[0, 1, 0, 0]);
    out.extend_from_slice(&body);
    Ok(out)
}

/// A ROS message type: its full name and its fields as `(ROS type, name)` in order.
pub trait RosMessage {
    /// `pkg/msg/Type`.
    const NAME: &'static str;
    /// Fields in `.msg` order.
    const FIELDS: &'static [(&'static str, &'static str)];
}

/// `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, `< 1e9`.
    pub nanosec: u32,
}

impl Time {
    /// Seconds as `f64`.
    pub fn as_secs_f64(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }

    /// From seconds (clamped to the representable range; NaN → 0).
    pub fn from_secs_f64(t: f64) -> Self {
        if !t.is_finite() {
            return Time::default();
        }
        let t = t.clamp(f64::from(i32::MIN), f64::from(i32::MAX));
        let sec = t.floor();
        let nanosec = (((t - sec) * 1e9).round() as u32).min(999_999_999);
        Time {
            sec: sec as i32,
            nanosec,
        }
    }

    /// True for the zero time (used as "not given").
    pub fn is_zero(&self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }
}

impl RosMessage for Time {
    const NAME: &'static str = "builtin_interfaces/msg/Time";
    const FIELDS: &'static [(&'static str, &'static str)] =
        &[("int32", "sec"), ("uint32", "nanosec")];
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Time stamp.
    pub stamp: Time,
    /// Frame id.
    pub frame_id: String,
}

impl RosMessage for Header {
    const NAME: &'static str = "std_msgs/msg/Header";
    const FIELDS: &'static [(&'static str, &'static str)] =
        &[("builtin_interfaces/Time", "stamp"), ("string", "frame_id")];
}

/// `speed_advisor_msgs/StopTarget`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StopTarget {
    /// Header.
    pub header: Header,
    /// Stop id.
    pub stop_id: u32,
    /// Distance to the stop, m.
    pub distance_m: f64,
    /// Target average speed, m/s.
    pub avg_speed_mps: f64,
    /// Target arrival time (zero: not given).
    pub arrival_time: Time,
    /// Speed limit, m/s.
    pub speed_limit_mps: f64,
}

impl RosMessage for StopTarget {
    const NAME: &'static str = "speed_advisor_msgs/msg/StopTarget";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("std_msgs/Header", "header"),
        ("uint32", "stop_id"),
        ("float64", "distance_m"),
        ("float64", "avg_speed_mps"),
        ("builtin_interfaces/Time", "arrival_time"),
        ("float64", "speed_limit_mps"),
    ];
}

/// `speed_advisor_msgs/VehicleState`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct VehicleState {
    /// Header.
    pub header: Header,
    /// Speed, m/s.
    pub speed_mps: f64,
    /// Acceleration, m/s².
    pub accel_mps2: f64,
    /// Odometer, m.
    pub odometer_m: f64,
}

impl RosMessage for VehicleState {
    const NAME: &'static str = "speed_advisor_msgs/msg/VehicleState";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("std_msgs/Header", "header"),
        ("float64", "speed_mps"),
        ("float64", "accel_mps2"),
        ("float64", "odometer_m"),
    ];
}

/// `speed_advisor_msgs/SpeedProfile`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SpeedProfile {
    /// Header.
    pub header: Header,
    /// Stop id.
    pub stop_id: u32,
    /// Step between setpoints, s.
    pub dt_s: f64,
    /// Speed setpoints, m/s.
    pub speeds_mps: Vec<f64>,
    /// Distances to go, m.
    pub distances_to_go_m: Vec<f64>,
    /// Advised speed now, m/s.
    pub advised_speed_mps: f64,
    /// Predicted battery energy to the stop, J.
    pub predicted_energy_j: f64,
    /// Typical profile's energy, J.
    pub typical_energy_j: f64,
    /// Status (see the `.msg` file).
    pub status: String,
    /// One-line detail.
    pub detail: String,
    /// SQP iterations.
    pub iterations: u32,
    /// Solve time, s.
    pub solve_time_s: f64,
}

impl RosMessage for SpeedProfile {
    const NAME: &'static str = "speed_advisor_msgs/msg/SpeedProfile";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("std_msgs/Header", "header"),
        ("uint32", "stop_id"),
        ("float64", "dt_s"),
        ("float64[]", "speeds_mps"),
        ("float64[]", "distances_to_go_m"),
        ("float64", "advised_speed_mps"),
        ("float64", "predicted_energy_j"),
        ("float64", "typical_energy_j"),
        ("string", "status"),
        ("string", "detail"),
        ("uint32", "iterations"),
        ("float64", "solve_time_s"),
    ];
}

/// `speed_advisor_msgs/EnergyPrediction`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyPrediction {
    /// Header.
    pub header: Header,
    /// Stop id.
    pub stop_id: u32,
    /// Predicted battery energy to the stop, J.
    pub predicted_energy_j: f64,
    /// Energy used so far in the segment, J.
    pub used_energy_j: f64,
    /// Typical profile's energy, J.
    pub typical_energy_j: f64,
    /// Expected saving, %.
    pub saving_pct: f64,
}

impl RosMessage for EnergyPrediction {
    const NAME: &'static str = "speed_advisor_msgs/msg/EnergyPrediction";
    const FIELDS: &'static [(&'static str, &'static str)] = &[
        ("std_msgs/Header", "header"),
        ("uint32", "stop_id"),
        ("float64", "predicted_energy_j"),
        ("float64", "used_energy_j"),
        ("float64", "typical_energy_j"),
        ("float64", "saving_pct"),
    ];
}

/// `std_msgs/Float64`: the advised speed for plain plotting tools.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64 {
    /// The value.
    pub data: f64,
}

impl RosMessage for Float64 {
    const NAME: &'static str = "std_msgs/msg/Float64";
    const FIELDS: &'static [(&'static str, &'static str)] = &[("float64", "data")];
}

/// `rosgraph_msgs/Clock`, as `ros2 bag play --clock` publishes on `/clock`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    /// The simulated time.
    pub clock: Time,
}

impl RosMessage for Clock {
    const NAME: &'static str = "rosgraph_msgs/msg/Clock";
    const FIELDS: &'static [(&'static str, &'static str)] = &[("builtin_interfaces/Time", "clock")];
}

/// `diagnostic_msgs/KeyValue`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    /// Key.
    pub key: String,
    /// Value, as text.
    pub value: String,
}

/// `diagnostic_msgs/DiagnosticStatus` (levels: 0 OK, 1 WARN, 2 ERROR, 3 STALE).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// Level.
    pub level: u8,
    /// Name of the component.
    pub name: String,
    /// Human-readable message.
    pub message: String,
    /// Hardware id.
    pub hardware_id: String,
    /// Values.
    pub values: Vec<KeyValue>,
}

/// `diagnostic_msgs/DiagnosticArray`, published on `/diagnostics`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Header.
    pub header: Header,
    /// One status per component.
    pub status: Vec<DiagnosticStatus>,
}

/// A fixed array of 36 `float64` (a 6×6 covariance), CDR-encoded without a length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Covariance36(pub [f64; 36]);

impl Default for Covariance36 {
    fn default() -> Self {
        Covariance36([0.0; 36])
    }
}

impl Serialize for Covariance36 {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(36)?;
        for x in &self.0 {
            t.serialize_element(x)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance36 {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Covariance36;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 float64")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<Covariance36, A::Error> {
                let mut out = [0.0; 36];
                for (i, slot) in out.iter_mut().enumerate() {
                    *slot = seq
                        .next_element()?
                        .ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance36(out))
            }
        }
        d.deserialize_tuple(36, V)
    }
}

/// `geometry_msgs/Point` (also used for `Vector3`, which has the same layout).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/Quaternion`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `geometry_msgs/PoseWithCovariance` (`Pose` = position + orientation).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
    /// Covariance.
    pub covariance: Covariance36,
}

/// `geometry_msgs/TwistWithCovariance` (`Twist` = linear + angular `Vector3`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// Linear velocity, m/s (x forward in the child frame).
    pub linear: Point,
    /// Angular velocity, rad/s.
    pub angular: Point,
    /// Covariance.
    pub covariance: Covariance36,
}

/// `nav_msgs/Odometry`, accepted as the vehicle-state input.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Header.
    pub header: Header,
    /// Child frame id.
    pub child_frame_id: String,
    /// Pose.
    pub pose: PoseWithCovariance,
    /// Twist.
    pub twist: TwistWithCovariance,
}

/// Turns a stream of `nav_msgs/Odometry` into vehicle states: speed from the twist
/// (`|linear|`), acceleration from consecutive speeds, odometer from the path length of
/// the position.
#[derive(Debug, Clone, Default)]
pub struct OdometryTracker {
    last: Option<(f64, Point, f64)>,
    odometer_m: f64,
}

impl OdometryTracker {
    /// The vehicle state of the next odometry message.
    pub fn to_advisor(&mut self, m: &Odometry) -> advisor::VehicleState {
        let t = m.header.stamp.as_secs_f64();
        let l = m.twist.linear;
        let speed = (l.x * l.x + l.y * l.y + l.z * l.z).sqrt();
        let p = m.pose.position;
        let mut accel = 0.0;
        if let Some((t0, p0, v0)) = self.last {
            let step = ((p.x - p0.x).powi(2) + (p.y - p0.y).powi(2) + (p.z - p0.z).powi(2)).sqrt();
            if step.is_finite() {
                self.odometer_m += step;
            }
            if t > t0 {
                accel = (speed - v0) / (t - t0);
            }
        }
        self.last = Some((t, p, speed));
        advisor::VehicleState {
            stamp_s: t,
            speed_mps: speed,
            accel_mps2: accel,
            odometer_m: self.odometer_m,
        }
    }
}

impl StopTarget {
    /// The advisor's view of this message (stamps in seconds).
    pub fn to_advisor(&self) -> advisor::StopTarget {
        advisor::StopTarget {
            stamp_s: self.header.stamp.as_secs_f64(),
            stop_id: self.stop_id,
            distance_m: self.distance_m,
            avg_speed_mps: self.avg_speed_mps,
            arrival_time_s: if self.arrival_time.is_zero() {
                0.0
            } else {
                self.arrival_time.as_secs_f64()
            },
            speed_limit_mps: self.speed_limit_mps,
        }
    }
}

impl VehicleState {
    /// The advisor's view of this message.
    pub fn to_advisor(&self) -> advisor::VehicleState {
        advisor::VehicleState {
            stamp_s: self.header.stamp.as_secs_f64(),
            speed_mps: self.speed_mps,
            accel_mps2: self.accel_mps2,
            odometer_m: self.odometer_m,
        }
    }
}

impl SpeedProfile {
    /// The message for an advice.
    pub fn from_advice(a: &Advice, frame_id: &str) -> Self {
        SpeedProfile {
            header: Header {
                stamp: Time::from_secs_f64(a.stamp_s),
                frame_id: frame_id.to_string(),
            },
            stop_id: a.stop_id,
            dt_s: a.dt_s,
            speeds_mps: a.speeds_mps.clone(),
            distances_to_go_m: a.distances_to_go_m.clone(),
            advised_speed_mps: a.advised_speed_mps,
            predicted_energy_j: a.predicted_energy_j,
            typical_energy_j: a.typical_energy_j,
            status: a.status.as_str().to_string(),
            detail: a.detail.clone(),
            iterations: u32::try_from(a.iterations).unwrap_or(u32::MAX),
            solve_time_s: a.solve_time.as_secs_f64(),
        }
    }
}

impl EnergyPrediction {
    /// The message for an advice.
    pub fn from_advice(a: &Advice, frame_id: &str) -> Self {
        EnergyPrediction {
            header: Header {
                stamp: Time::from_secs_f64(a.stamp_s),
                frame_id: frame_id.to_string(),
            },
            stop_id: a.stop_id,
            predicted_energy_j: a.predicted_energy_j,
            used_energy_j: a.used_energy_j,
            typical_energy_j: a.typical_energy_j,
            saving_pct: a.saving_pct(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odometry_gives_speed_and_path_length() {
        let mut tr = OdometryTracker::default();
        let mk = |t: f64, x: f64, y: f64, vx: f64| Odometry {
            header: Header {
                stamp: Time::from_secs_f64(t),
                frame_id: "odom".into(),
            },
            pose: PoseWithCovariance {
                position: Point { x, y, z: 0.0 },
                ..Default::default()
            },
            twist: TwistWithCovariance {
                linear: Point {
                    x: vx,
                    y: 0.0,
                    z: 0.0,
                },
                ..Default::default()
            },
            ..Default::default()
        };
        let a = tr.to_advisor(&mk(1.0, 0.0, 0.0, 2.0));
        assert_eq!((a.speed_mps, a.odometer_m), (2.0, 0.0));
        let b = tr.to_advisor(&mk(2.0, 3.0, 4.0, 4.0));
        assert!((b.odometer_m - 5.0).abs() < 1e-12 && (b.accel_mps2 - 2.0).abs() < 1e-12);
    }

    #[test]
    fn cdr_round_trips_both_byte_orders_and_padding() {
        let m = StopTarget {
            header: Header {
                stamp: Time::from_secs_f64(3.5),
                frame_id: "map".into(),
            },
            stop_id: 7,
            distance_m: 350.0,
            avg_speed_mps: 7.0,
            arrival_time: Time::default(),
            speed_limit_mps: 20.0,
        };
        let mut bytes = encode_cdr(&m).unwrap();
        assert_eq!(decode_cdr::<StopTarget>(&bytes).unwrap(), m);
        bytes.extend_from_slice(&[0, 0, 0]);
        assert_eq!(
            decode_cdr::<StopTarget>(&bytes).unwrap(),
            m,
            "3 bytes of padding"
        );
        bytes.push(0);
        let e = decode_cdr::<StopTarget>(&bytes).unwrap_err();
        assert!(matches!(e, CdrError::TrailingBytes { extra: 4, .. }), "{e}");
        // Big-endian: header 00 00, body in network order.
        let mut be = vec![0, 0, 0, 0];
        be.extend(cdr_encoding::to_vec::<_, BigEndian>(&Float64 { data: -1.25 }).unwrap());
        assert_eq!(decode_cdr::<Float64>(&be).unwrap().data, -1.25);
    }

    #[test]
    fn cdr_rejects_other_encodings_and_short_input() {
        let e = decode_cdr::<Clock>(&[0, 1]).unwrap_err();
        assert!(matches!(e, CdrError::TooShort { len: 2, .. }), "{e}");
        let e = decode_cdr::<Clock>(&[0, 7, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0]).unwrap_err();
        assert!(
            e.to_string().contains("0x0007") && e.to_string().contains("Clock"),
            "{e}"
        );
        let e = decode_cdr::<Clock>(&[0, 1, 0, 0, 1, 0]).unwrap_err();
        assert!(matches!(e, CdrError::Body { .. }), "{e}");
    }

    #[test]
    fn cdr_huge_lengths_fail_without_allocating() {
        // A SpeedProfile whose first sequence claims 2^32 - 1 elements, and a string
        // claiming 4 GiB: both must fail at once (no allocation of that size).
        let mut p = encode_cdr(&SpeedProfile::default()).unwrap();
        // Layout: header(4) stamp(8) frame_id len(4)+NUL(1)+pad(3) stop_id(4) pad(4) dt(8)
        // then the u32 count of speeds_mps.
        let at = CDR_HEADER_LEN + 8 + 8 + 4 + 4 + 8;
        assert_eq!(&p[at..at + 4], &[0, 0, 0, 0]);
        p[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        let t = std::time::Instant::now();
        assert!(matches!(
            decode_cdr::<SpeedProfile>(&p),
            Err(CdrError::Body { .. })
        ));
        let mut s = encode_cdr(&Header::default()).unwrap();
        s[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(
            decode_cdr::<Header>(&s),
            Err(CdrError::Body { .. })
        ));
        assert!(t.elapsed() < std::time::Duration::from_secs(1));
    }

    #[test]
    fn time_round_trips_and_clamps() {
        let t = Time::from_secs_f64(12.25);
        assert_eq!(
            t,
            Time {
                sec: 12,
                nanosec: 250_000_000
            }
        );
        assert!((t.as_secs_f64() - 12.25).abs() < 1e-12);
        assert_eq!(Time::from_secs_f64(f64::NAN), Time::default());
        assert_eq!(Time::from_secs_f64(f64::INFINITY), Time::default());
        assert_eq!(Time::from_secs_f64(1e300).sec, i32::MAX);
    }
}
