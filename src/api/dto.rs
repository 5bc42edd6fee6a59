//! Wire types: what the JSON API reads and writes, with their OpenAPI schemas.
//!
//! Matrices are row-major arrays of rows; quaternions are `{"w","x","y","z"}`; RPY is
//! `[roll, pitch, yaw]` with `R = Rz(yaw)·Ry(pitch)·Rx(roll)`. Units: m, rad, kg.

use nalgebra::{IsometryMatrix3, UnitQuaternion};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::kinematics::ik::{IkAnswer, Solver};
use crate::kinematics::{Chain, RobotKinematics};
use crate::model::{Geometry, JointKind, Robot};
use crate::store::StoredRobot;

/// A 4×4 homogeneous transform, row-major (`pose[0]` is the first row).
pub type Matrix4Rows = [[f64; 4]; 4];

/// A unit quaternion.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, ToSchema, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Quaternion {
    pub w: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// A pose in four equivalent forms.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Pose {
    /// 4×4 homogeneous transform, row-major.
    #[schema(value_type = Vec<Vec<f64>>, example = json!([[0.2674, -0.597, 0.7563, 1.0555], [0.5123, -0.5767, -0.6363, 0.3742], [0.8161, 0.5577, 0.1516, 0.7578], [0.0, 0.0, 0.0, 1.0]]))]
    pub pose: Matrix4Rows,
    /// Translation `[x, y, z]` in metres.
    pub position: [f64; 3],
    /// Rotation as a unit quaternion with `w >= 0`.
    pub quaternion: Quaternion,
    /// Rotation as `[roll, pitch, yaw]` in radians (URDF convention).
    pub rpy: [f64; 3],
}

impl From<&IsometryMatrix3<f64>> for Pose {
    fn from(t: &IsometryMatrix3<f64>) -> Self {
        let h = t.to_homogeneous();
        let mut pose = [[0.0; 4]; 4];
        for (r, row) in pose.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                *v = h[(r, c)];
            }
        }
        let q = UnitQuaternion::from_rotation_matrix(&t.rotation);
        let sign = if q.w < 0.0 { -1.0 } else { 1.0 };
        let (roll, pitch, yaw) = t.rotation.euler_angles();
        let p = t.translation.vector;
        Pose {
            pose,
            position: [p.x, p.y, p.z],
            quaternion: Quaternion {
                w: sign * q.w,
                x: sign * q.i,
                y: sign * q.j,
                z: sign * q.k,
            },
            rpy: [roll, pitch, yaw],
        }
    }
}

impl Pose {
    /// Whether every number is finite (a non-finite output is a bug, never sent).
    pub fn is_finite(&self) -> bool {
        self.pose.iter().flatten().all(|v| v.is_finite())
    }
}

/// URDF joint type.
#[derive(Debug, Clone, Copy, Serialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum JointType {
    Fixed,
    Revolute,
    Continuous,
    Prismatic,
    Floating,
    Planar,
    Spherical,
}

impl From<JointKind> for JointType {
    fn from(k: JointKind) -> Self {
        match k {
            JointKind::Fixed => JointType::Fixed,
            JointKind::Revolute => JointType::Revolute,
            JointKind::Continuous => JointType::Continuous,
            JointKind::Prismatic => JointType::Prismatic,
            JointKind::Floating => JointType::Floating,
            JointKind::Planar => JointType::Planar,
            JointKind::Spherical => JointType::Spherical,
        }
    }
}

/// An `<origin>`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct OriginDto {
    /// Translation in metres.
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw in radians.
    pub rpy: [f64; 3],
}

/// Limits of a moving joint.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct LimitsDto {
    /// Lower position limit (rad or m); `null` when unlimited.
    pub lower: Option<f64>,
    /// Upper position limit (rad or m); `null` when unlimited.
    pub upper: Option<f64>,
    /// Maximum effort (N·m or N); `null` when unbounded.
    pub effort: Option<f64>,
    /// Maximum velocity (rad/s or m/s); `null` when unbounded.
    pub velocity: Option<f64>,
}

/// A `<mimic>` relation: `q = multiplier·q_joint + offset`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct MimicDto {
    /// The joint followed.
    pub joint: String,
    pub multiplier: f64,
    pub offset: f64,
}

/// A joint of the robot.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct JointSummary {
    pub name: String,
    #[serde(rename = "type")]
    pub joint_type: JointType,
    pub parent: String,
    pub child: String,
    pub origin: OriginDto,
    /// Unit motion axis in the joint frame.
    pub axis: [f64; 3],
    /// `null` for fixed, floating, planar and spherical joints.
    pub limits: Option<LimitsDto>,
    pub mimic: Option<MimicDto>,
}

/// A visual primitive of a link, for drawing.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum GeometryDto {
    /// Box with full side lengths (m).
    Box { size: [f64; 3] },
    /// Cylinder along local Z.
    Cylinder { radius: f64, length: f64 },
    /// Capsule along local Z.
    Capsule { radius: f64, length: f64 },
    /// Sphere.
    Sphere { radius: f64 },
    /// Mesh file reference (never opened by the service).
    Mesh { filename: String, scale: [f64; 3] },
}

impl From<&Geometry> for GeometryDto {
    fn from(g: &Geometry) -> Self {
        match g {
            Geometry::Box { size } => GeometryDto::Box { size: *size },
            Geometry::Cylinder { radius, length } => GeometryDto::Cylinder {
                radius: *radius,
                length: *length,
            },
            Geometry::Capsule { radius, length } => GeometryDto::Capsule {
                radius: *radius,
                length: *length,
            },
            Geometry::Sphere { radius } => GeometryDto::Sphere { radius: *radius },
            Geometry::Mesh { filename, scale } => GeometryDto::Mesh {
                filename: filename.clone(),
                scale: *scale,
            },
        }
    }
}

/// A `<visual>` of a link.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct VisualDto {
    /// Pose of the geometry in the link frame.
    pub origin: OriginDto,
    pub geometry: GeometryDto,
    /// RGBA in [0, 1], from the material; `null` when none is given.
    pub color: Option<[f64; 4]>,
}

/// A link of the robot.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct LinkSummary {
    pub name: String,
    /// The joint whose child this link is; `null` for the root.
    pub parent_joint: Option<String>,
    /// Mass in kg, when the URDF gives an inertial.
    pub mass: Option<f64>,
    pub visuals: Vec<VisualDto>,
}

/// A chain from `base` to `tip`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct ChainSummary {
    pub base: String,
    pub tip: String,
    /// Names of the joints that make up `q`, base to tip.
    pub joints: Vec<String>,
    pub dof: usize,
    /// The inverse kinematics solver chosen for this chain's geometry.
    pub ik: IkSummary,
}

/// Names of a chain's base, tip and `q` joints, as every kinematic answer reports them.
pub fn chain_names(robot: &Robot, chain: &Chain) -> (String, String, Vec<String>) {
    (
        robot.links[chain.base].name.clone(),
        robot.links[chain.tip].name.clone(),
        chain.joints.iter().map(|&j| robot.joints[j].name.clone()).collect(),
    )
}

impl ChainSummary {
    /// Describes `chain` of `robot`.
    pub fn new(robot: &Robot, chain: &Chain) -> Self {
        let (base, tip, joints) = chain_names(robot, chain);
        ChainSummary {
            base,
            tip,
            joints,
            dof: chain.dof(),
            ik: IkSummary::from(&chain.ik),
        }
    }
}

/// A leaf link and the number of independent moving joints from the root to it.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct TipSummary {
    pub link: String,
    pub dof: usize,
}

/// Everything a client needs to know about a robot.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct RobotSummary {
    /// `cobot` for the built-in robot, else the first 16 hex digits of the SHA-256 of the URDF.
    #[schema(example = "cobot")]
    pub id: String,
    #[schema(example = "cobot")]
    pub name: String,
    pub builtin: bool,
    /// Root link.
    pub root: String,
    pub links: Vec<LinkSummary>,
    pub joints: Vec<JointSummary>,
    /// The default chain (root → the leaf with the most moving joints), `null` when it
    /// cannot be built (the reason is in `warnings`).
    pub default_chain: Option<ChainSummary>,
    /// Leaf links, document order.
    pub candidate_tips: Vec<TipSummary>,
    /// Things accepted but worth knowing.
    pub warnings: Vec<String>,
}

fn origin_dto(o: &crate::model::Origin) -> OriginDto {
    OriginDto { xyz: o.xyz, rpy: o.rpy }
}

impl From<&StoredRobot> for RobotSummary {
    fn from(stored: &StoredRobot) -> Self {
        let kin: &RobotKinematics = &stored.kinematics;
        let robot = kin.robot();
        let links = robot
            .links
            .iter()
            .map(|l| LinkSummary {
                name: l.name.clone(),
                parent_joint: l.parent_joint.map(|j| robot.joints[j].name.clone()),
                mass: l.inertial.as_ref().map(|i| i.mass),
                visuals: l
                    .visuals
                    .iter()
                    .map(|v| VisualDto {
                        origin: origin_dto(&v.origin),
                        geometry: (&v.geometry).into(),
                        color: v.color,
                    })
                    .collect(),
            })
            .collect();
        let joints = robot
            .joints
            .iter()
            .map(|j| JointSummary {
                name: j.name.clone(),
                joint_type: j.kind.into(),
                parent: robot.links[j.parent].name.clone(),
                child: robot.links[j.child].name.clone(),
                origin: origin_dto(&j.origin),
                axis: [j.axis.x, j.axis.y, j.axis.z],
                limits: j.limits.map(|l| LimitsDto {
                    lower: l.position.map(|p| p.0),
                    upper: l.position.map(|p| p.1),
                    effort: l.effort,
                    velocity: l.velocity,
                }),
                mimic: j.mimic.map(|m| MimicDto {
                    joint: robot.joints[m.leader].name.clone(),
                    multiplier: m.multiplier,
                    offset: m.offset,
                }),
            })
            .collect();
        let mut warnings = robot.warnings.clone();
        let default_chain = match kin.default_chain() {
            Ok(chain) => Some(ChainSummary::new(robot, chain)),
            Err(e) => {
                warnings.push(format!("no default chain: {e}"));
                None
            }
        };
        RobotSummary {
            id: stored.id.clone(),
            name: robot.name.clone(),
            builtin: stored.builtin,
            root: robot.links[robot.root].name.clone(),
            links,
            joints,
            default_chain,
            candidate_tips: kin
                .candidate_tips()
                .into_iter()
                .map(|(l, dof)| TipSummary {
                    link: robot.links[l].name.clone(),
                    dof,
                })
                .collect(),
            warnings,
        }
    }
}

/// One line of `GET /robots`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct RobotListItem {
    #[schema(example = "cobot")]
    pub id: String,
    #[schema(example = "cobot")]
    pub name: String,
    pub builtin: bool,
    pub links: usize,
    pub joints: usize,
    /// Degrees of freedom of the default chain (0 when there is none).
    pub dof: usize,
}

impl From<&StoredRobot> for RobotListItem {
    fn from(stored: &StoredRobot) -> Self {
        let robot = stored.kinematics.robot();
        RobotListItem {
            id: stored.id.clone(),
            name: robot.name.clone(),
            builtin: stored.builtin,
            links: robot.links.len(),
            joints: robot.joints.len(),
            dof: stored.kinematics.default_chain().map_or(0, |c| c.dof()),
        }
    }
}

/// `GET /robots`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct RobotList {
    pub robots: Vec<RobotListItem>,
}

/// `POST /robots` with `content-type: application/json`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UploadRobot {
    /// The URDF document as a string.
    #[schema(example = "<robot name=\"one\"><link name=\"base\"/></robot>")]
    pub urdf: String,
}

/// `POST /fk`: give exactly one of `q` and `qs`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"robot": "cobot", "q": [0.5, 1.0, -0.8, 0.2, -0.4, 0.6]}))]
pub struct FkRequest {
    /// Robot id; default `cobot`.
    pub robot: Option<String>,
    /// One configuration, base to tip (rad or m).
    #[schema(example = json!([0.5, 1.0, -0.8, 0.2, -0.4, 0.6]))]
    pub q: Option<Vec<f64>>,
    /// A batch of configurations.
    pub qs: Option<Vec<Vec<f64>>>,
    /// Base link; default the root link.
    pub base: Option<String>,
    /// Tip link; default the default chain's tip.
    pub tip: Option<String>,
    /// Also return the pose of every link in the base frame.
    #[serde(default)]
    pub frames: bool,
}

/// The pose of one link.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct LinkFrame {
    pub link: String,
    #[serde(flatten)]
    pub pose: Pose,
}

/// One configuration's result in a batch.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct FkPose {
    #[serde(flatten)]
    pub pose: Pose,
    /// Every link's pose in the base frame (with `frames: true`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames: Option<Vec<LinkFrame>>,
}

/// `POST /fk` answer: the tip pose in the base frame. For `q` the pose fields (and, with
/// `frames: true`, `frames`) are present; for `qs` only `poses` is.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct FkResponse {
    pub robot: String,
    pub base: String,
    pub tip: String,
    /// Names of the joints of `q`, base to tip.
    pub joints: Vec<String>,
    /// For `q`: 4×4 homogeneous transform of the tip in the base frame, row-major.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Vec<Vec<f64>>>)]
    pub pose: Option<Matrix4Rows>,
    /// For `q`: translation `[x, y, z]` in metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position: Option<[f64; 3]>,
    /// For `q`: rotation as a unit quaternion with `w >= 0`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub quaternion: Option<Quaternion>,
    /// For `q`: rotation as `[roll, pitch, yaw]` in radians.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rpy: Option<[f64; 3]>,
    /// For `q` with `frames: true`: every link's pose in the base frame, document order.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames: Option<Vec<LinkFrame>>,
    /// For `qs`: one result per configuration, in order.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub poses: Option<Vec<FkPose>>,
}

/// `GET /healthz`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct Health {
    #[schema(example = "ok")]
    pub status: &'static str,
    /// Number of robots loaded (including the built-in one).
    pub robots: usize,
    #[schema(example = "0.1.0")]
    pub version: &'static str,
}

/// What to do with IK solutions outside the joint limits.
#[derive(Debug, Clone, Copy, Deserialize, ToSchema, Default, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum LimitsModeDto {
    /// Return them with `within_limits: false`.
    #[default]
    Flag,
    /// Drop them (and move the others by 2π into the limits where needed).
    Enforce,
}

/// A target pose, in one of three forms (untagged: the shape tells which).
#[derive(Debug, Clone, Serialize, ToSchema)]
#[serde(untagged)]
#[schema(example = json!([[0.2674, -0.597, 0.7563, 1.0555], [0.5123, -0.5767, -0.6363, 0.3742], [0.8161, 0.5577, 0.1516, 0.7578], [0.0, 0.0, 0.0, 1.0]]))]
pub enum Target {
    /// A 4×4 homogeneous transform, row-major; the bottom row must be `[0, 0, 0, 1]` and the
    /// rotation orthonormal within 1e-3 (it is projected onto the nearest rotation).
    #[schema(value_type = Vec<Vec<f64>>)]
    Matrix(Matrix4Rows),
    /// Position and unit quaternion (norm within 1e-3 of 1; it is normalised).
    PositionQuaternion { position: [f64; 3], quaternion: Quaternion },
    /// Position and `[roll, pitch, yaw]`.
    PositionRpy { position: [f64; 3], rpy: [f64; 3] },
}

/// `POST /ik`: give exactly one of `target` and `targets`.
#[derive(Debug, Clone, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"robot": "cobot", "target": [[0.2674, -0.597, 0.7563, 1.0555], [0.5123, -0.5767, -0.6363, 0.3742], [0.8161, 0.5577, 0.1516, 0.7578], [0.0, 0.0, 0.0, 1.0]]}))]
pub struct IkRequest {
    /// Robot id; default `cobot`.
    pub robot: Option<String>,
    /// The tip pose in the base frame.
    #[schema(value_type = Option<Target>)]
    pub target: Option<serde_json::Value>,
    /// A batch of targets.
    #[schema(value_type = Option<Vec<Target>>)]
    pub targets: Option<Vec<serde_json::Value>>,
    /// Base link; default the root link.
    pub base: Option<String>,
    /// Tip link; default the default chain's tip.
    pub tip: Option<String>,
    /// Joint values to stay near: each angle is moved by multiples of 2π toward the seed
    /// where the limits allow, and joints left free by a singularity take the seed's value.
    pub seed: Option<Vec<f64>>,
    /// `flag` (default) or `enforce`.
    #[serde(default)]
    pub limits: LimitsModeDto,
}

/// Branch labels of a solution, as the course defines them.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct BranchDto {
    /// `front`: the wrist centre lies on the side the upper arm points to at q = 0.
    #[schema(example = "front")]
    pub shoulder: &'static str,
    /// `positive` when sin q5 ≥ 0 (measured from the wrist singularity).
    #[schema(example = "positive")]
    pub wrist: &'static str,
    /// `positive` when sin q3 ≥ 0 (measured from full stretch).
    #[schema(example = "positive")]
    pub elbow: &'static str,
}

/// How far the FK of a solution is from the target.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct ResidualDto {
    pub position_m: f64,
    pub rotation_rad: f64,
}

/// Quality of one solution.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct IkDetail {
    pub branch: BranchDto,
    /// Whether every joint (up to multiples of 2π) is within its URDF limits.
    pub within_limits: bool,
    /// `null`, `"wrist"`, `"shoulder"` or `"elbow"`.
    #[schema(value_type = Option<String>, example = json!(null))]
    pub singular: Option<&'static str>,
    pub residual: ResidualDto,
}

/// Solutions for one target.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct IkResult {
    /// Joint vectors (rad), base to tip, in branch order.
    pub solutions: Vec<Vec<f64>>,
    /// One entry per solution.
    pub details: Vec<IkDetail>,
    /// Why there is no solution (only when `solutions` is empty).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// `POST /ik` answer. For `target` the fields `solutions`, `details` (and `reason`) are
/// present; for `targets`, `results`.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct IkResponse {
    pub robot: String,
    pub base: String,
    pub tip: String,
    /// Names of the joints of each solution, base to tip.
    pub joints: Vec<String>,
    #[schema(example = "analytic")]
    pub method: &'static str,
    #[schema(example = "three_parallel_two_intersecting")]
    pub family: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solutions: Option<Vec<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub details: Option<Vec<IkDetail>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub results: Option<Vec<IkResult>>,
}

/// The course's parameters of a UR-style arm (m).
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct CourseParametersDto {
    pub d1: f64,
    pub a2: f64,
    pub a3: f64,
    pub d4: f64,
    pub d5: f64,
    pub d6: f64,
}

/// How far the URDF is from the family's ideal geometry.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct FamilyChecksDto {
    pub parallel_2_3_rad: f64,
    pub parallel_2_4_rad: f64,
    pub distance_5_6_m: f64,
}

/// The IK solver of a chain.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct IkSummary {
    /// `"analytic"`, or `null` when no closed form applies.
    pub method: Option<&'static str>,
    /// The geometry family, e.g. `three_parallel_two_intersecting`.
    pub family: Option<&'static str>,
    /// Why no closed form applies (which test failed, by how much).
    pub reason: Option<String>,
    /// The course's d1…d6, where they apply.
    pub parameters: Option<CourseParametersDto>,
    pub checks: Option<FamilyChecksDto>,
}

impl From<&Solver> for IkSummary {
    fn from(solver: &Solver) -> Self {
        match solver {
            Solver::ThreeParallel(s) => IkSummary {
                method: solver.method(),
                family: solver.family(),
                reason: None,
                parameters: s.course.map(|p| CourseParametersDto {
                    d1: p.d1,
                    a2: p.a2,
                    a3: p.a3,
                    d4: p.d4,
                    d5: p.d5,
                    d6: p.d6,
                }),
                checks: Some(FamilyChecksDto {
                    parallel_2_3_rad: s.checks.parallel_2_3_rad,
                    parallel_2_4_rad: s.checks.parallel_2_4_rad,
                    distance_5_6_m: s.checks.distance_5_6_m,
                }),
            },
            Solver::None { reason } => IkSummary {
                method: None,
                family: None,
                reason: Some(reason.clone()),
                parameters: None,
                checks: None,
            },
        }
    }
}

impl From<&IkAnswer> for IkResult {
    fn from(answer: &IkAnswer) -> Self {
        let sign = |positive: bool| if positive { "positive" } else { "negative" };
        IkResult {
            solutions: answer.solutions.iter().map(|s| s.q.clone()).collect(),
            details: answer
                .solutions
                .iter()
                .map(|s| IkDetail {
                    branch: BranchDto {
                        shoulder: if s.branch.shoulder_front { "front" } else { "back" },
                        wrist: sign(s.branch.wrist_positive),
                        elbow: sign(s.branch.elbow_positive),
                    },
                    within_limits: s.within_limits,
                    singular: s.singular.map(|x| x.as_str()),
                    residual: s.residual.map_or(
                        ResidualDto {
                            position_m: 0.0,
                            rotation_rad: 0.0,
                        },
                        |r| ResidualDto {
                            position_m: r.position_m,
                            rotation_rad: r.rotation_rad,
                        },
                    ),
                })
                .collect(),
            reason: answer.reason.clone(),
        }
    }
}
