"""The node's messages as Cyclone DDS IDL types, named as ROS 2 names them on the wire
(`pkg::msg::dds_::Type_`), plain CDR (final structs)."""
from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint8, uint32


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


def stamp(t: float) -> Time:
    sec = int(t // 1)
    return Time(sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def secs(t: Time) -> float:
    return t.sec + t.nanosec * 1e-9


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class StopTarget(IdlStruct, typename="speed_advisor_msgs::msg::dds_::StopTarget_"):
    header: Header = field(default_factory=Header)
    stop_id: uint32 = 0
    distance_m: float64 = 0.0
    avg_speed_mps: float64 = 0.0
    arrival_time: Time = field(default_factory=Time)
    speed_limit_mps: float64 = 0.0


@dataclass
class VehicleState(IdlStruct, typename="speed_advisor_msgs::msg::dds_::VehicleState_"):
    header: Header = field(default_factory=Header)
    speed_mps: float64 = 0.0
    accel_mps2: float64 = 0.0
    odometer_m: float64 = 0.0


@dataclass
class SpeedProfile(IdlStruct, typename="speed_advisor_msgs::msg::dds_::SpeedProfile_"):
    header: Header = field(default_factory=Header)
    stop_id: uint32 = 0
    dt_s: float64 = 0.0
    speeds_mps: sequence[float64] = field(default_factory=list)
    distances_to_go_m: sequence[float64] = field(default_factory=list)
    advised_speed_mps: float64 = 0.0
    predicted_energy_j: float64 = 0.0
    typical_energy_j: float64 = 0.0
    status: str = ""
    detail: str = ""
    iterations: uint32 = 0
    solve_time_s: float64 = 0.0


@dataclass
class EnergyPrediction(IdlStruct, typename="speed_advisor_msgs::msg::dds_::EnergyPrediction_"):
    header: Header = field(default_factory=Header)
    stop_id: uint32 = 0
    predicted_energy_j: float64 = 0.0
    used_energy_j: float64 = 0.0
    typical_energy_j: float64 = 0.0
    saving_pct: float64 = 0.0


@dataclass
class Float64(IdlStruct, typename="std_msgs::msg::dds_::Float64_"):
    data: float64 = 0.0


@dataclass
class Clock(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time = field(default_factory=Time)


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: uint8 = 0
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: sequence[KeyValue] = field(default_factory=list)


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header = field(default_factory=Header)
    status: sequence[DiagnosticStatus] = field(default_factory=list)


from cyclonedds.idl.types import array  # noqa: E402


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose = field(default_factory=Pose)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist = field(default_factory=Twist)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)
