//! `POST /fk`.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::batch::ItemError;
use super::input::{JointRows, JointValues};
use super::{AngleUnit, Matrix4Rows, Matrix4Schema, Pose, Quaternion};
use crate::kinematics::prepared::ChainNames;
use crate::kinematics::PreparedChain;

/// `POST /fk`: give exactly one of `q` and `qs`.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"robot": "cobot", "q": [0.5, 1.0, -0.8, 0.2, -0.4, 0.6]}))]
pub struct FkRequest {
    /// Robot id (from `POST /robots` or `GET /robots`); default `cobot`.
    pub robot: Option<String>,
    /// One configuration, base to tip (rad, or degrees with `angle_unit: "deg"`; m for
    /// prismatic joints). A single number is accepted for a one-joint chain.
    #[schema(example = json!([0.5, 1.0, -0.8, 0.2, -0.4, 0.6]))]
    pub q: Option<JointValues>,
    /// A batch of configurations, each answered on its own (see `poses`); a configuration that
    /// is not an array of numbers fails the request. A flat array of numbers is one
    /// configuration (one per number for a one-joint chain).
    pub qs: Option<JointRows>,
    /// Base link; default the root link.
    pub base: Option<String>,
    /// Tip link; default the robot's default tip (see `GET /robots/{id}`).
    pub tip: Option<String>,
    /// Also return the pose of every link in the base frame.
    #[serde(default)]
    pub frames: bool,
    /// `rad` (default) or `deg`, for `q`, `qs` and the answer's `rpy`.
    #[serde(default)]
    #[schema(value_type = Option<AngleUnit>)]
    pub angle_unit: AngleUnit,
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

/// One item of `poses`: the pose, or the item's own problem.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[serde(untagged)]
pub enum FkItem {
    Pose(FkPose),
    Error(ItemError),
}

impl FkResponse {
    /// An answer naming the robot and chain, without poses yet.
    pub fn new(id: &str, chain: &PreparedChain, angle_unit: AngleUnit) -> Self {
        let ChainNames { base, tip, joints } = chain.names().clone();
        FkResponse {
            robot: id.to_string(),
            base,
            tip,
            joints,
            angle_unit,
            pose: None,
            position: None,
            quaternion: None,
            rpy: None,
            frames: None,
            poses: None,
            warnings: Vec::new(),
            head: super::write::chain_head(id, chain),
        }
    }

    /// Sets the single configuration's pose (and frames).
    pub fn set_single(&mut self, FkPose { pose, frames }: FkPose) {
        self.pose = Some(pose.pose);
        self.position = Some(pose.position);
        self.quaternion = Some(pose.quaternion);
        self.rpy = Some(pose.rpy);
        self.frames = frames;
    }
}

impl crate::api::batch::BatchItem<FkPose> for FkItem {
    fn ok(pose: FkPose) -> Self {
        FkItem::Pose(pose)
    }
    fn failed(error: ItemError) -> Self {
        FkItem::Error(error)
    }
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()> {
        match self {
            FkItem::Pose(pose) => super::write::fk_pose(out, pose),
            FkItem::Error(e) => serde_json::to_writer(out, e),
        }
    }
}

/// `POST /fk` answer: the tip pose in the base frame. For `q` the pose fields (and, with
/// `frames: true`, `frames`) are present; for `qs` only `poses` is.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct FkResponse {
    pub robot: String,
    #[schema(value_type = String)]
    pub base: Arc<str>,
    #[schema(value_type = String)]
    pub tip: Arc<str>,
    /// Names of the joints of `q`, base to tip.
    #[schema(value_type = Vec<String>)]
    pub joints: Arc<[Arc<str>]>,
    /// The unit of `rpy` (and of the request's joint values).
    pub angle_unit: AngleUnit,
    /// For `q`: 4×4 homogeneous transform of the tip in the base frame, row-major.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Matrix4Schema>)]
    pub pose: Option<Matrix4Rows>,
    /// For `q`: translation `[x, y, z]` in metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(min_items = 3, max_items = 3)]
    pub position: Option<[f64; 3]>,
    /// For `q`: rotation as a unit quaternion with `w >= 0`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub quaternion: Option<Quaternion>,
    /// For `q`: rotation as `[roll, pitch, yaw]`, in `angle_unit`.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(min_items = 3, max_items = 3)]
    pub rpy: Option<[f64; 3]>,
    /// For `q` with `frames: true`: every link's pose in the base frame, document order.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames: Option<Vec<LinkFrame>>,
    /// For `qs`: one result per configuration, in order; a configuration that cannot be
    /// answered has `{"index", "error"}` instead.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub poses: Option<Vec<FkItem>>,
    /// Things worth knowing, e.g. joint values outside the URDF limits (degrees sent as
    /// radians?).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// `robot`, `base`, `tip` and `joints` as the direct writer writes them, kept with the
    /// chain; not a field of the answer.
    #[serde(skip)]
    pub head: Option<Arc<super::write::ChainHead>>,
}
