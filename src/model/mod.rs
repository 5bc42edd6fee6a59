//! The validated, immutable robot tree.
//!
//! A [`Robot`] is built once from URDF text by [`urdf::parse`] and never mutated
//! afterwards. Its invariants hold for every consumer, so nothing downstream
//! re-checks them:
//!
//! - there is at least one link, names of links and of joints are unique;
//! - the joints form a tree with exactly one root link (no cycles, one parent per link);
//! - every number is finite, every moving joint's axis is a unit vector;
//! - position limits satisfy `lower <= upper`, masses, efforts and velocities are >= 0,
//!   inertia tensors are symmetric positive semi-definite up to round-off;
//! - a mimic joint moves, names an existing moving joint other than itself, and mimic
//!   relations are acyclic.
//!
//! What a real URDF gets wrong without meaning harm is accepted and reported in
//! [`Robot::warnings`] (a mimic that cannot apply, a visual without usable geometry, an
//! indefinite inertia, ...); see [`urdf::parse`].
//!
//! Units: metres, radians, kilograms. Frames follow URDF: a joint's `origin` is the pose
//! of the joint frame in the parent link frame, `T = Trans(xyz)·Rz(yaw)·Ry(pitch)·Rx(roll)`,
//! and the child link frame coincides with the joint frame at zero joint value.

mod elements;
mod error;
pub mod inertia;
pub mod prescan;
pub mod urdf;

pub use error::{clip, prefix_on_char, UrdfError};
pub use inertia::RigidBodyInertia;
pub use prescan::ScanLimits;

use nalgebra::{IsometryMatrix3, Matrix3, Translation3, Unit, Vector3};

/// Index of a link in [`Robot::links`].
pub type LinkId = usize;
/// Index of a joint in [`Robot::joints`].
pub type JointId = usize;

/// An `<origin xyz rpy>` as written in the URDF and as the rigid transform it stands for.
#[derive(Debug, Clone, PartialEq)]
pub struct Origin {
    /// Translation in metres.
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw in radians (fixed axes X, Y, Z).
    pub rpy: [f64; 3],
    /// `Trans(xyz)·Rz(yaw)·Ry(pitch)·Rx(roll)`.
    pub transform: IsometryMatrix3<f64>,
}

impl Origin {
    /// Builds the transform of a URDF origin.
    pub fn new(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let rotation = nalgebra::Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        let transform = IsometryMatrix3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), rotation);
        Origin { xyz, rpy, transform }
    }

    /// The identity origin.
    pub fn identity() -> Self {
        Origin::new([0.0; 3], [0.0; 3])
    }
}

/// The kind of motion a joint allows, as URDF's `type` attribute names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum JointKind {
    /// No motion.
    Fixed,
    /// Rotation about the axis, within position limits.
    Revolute,
    /// Rotation about the axis without position limits.
    Continuous,
    /// Translation along the axis, within position limits.
    Prismatic,
    /// Six degrees of freedom; kept in the tree, refused in a chain.
    Floating,
    /// Motion in the plane normal to the axis; kept in the tree, refused in a chain.
    Planar,
    /// Three rotational degrees of freedom (URDF 1.2 extension); refused in a chain.
    Spherical,
}

impl JointKind {
    /// The URDF spelling of the type.
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Fixed => "fixed",
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
            JointKind::Floating => "floating",
            JointKind::Planar => "planar",
            JointKind::Spherical => "spherical",
        }
    }

    /// Whether the joint has one degree of freedom that a chain can drive.
    pub fn is_single_dof(self) -> bool {
        matches!(self, JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic)
    }

    /// Whether the joint rotates (revolute or continuous).
    pub fn is_rotational(self) -> bool {
        matches!(self, JointKind::Revolute | JointKind::Continuous)
    }
}

/// Limits of a moving joint. `position` is `None` when the joint is unlimited
/// (continuous joints, and revolute joints written with `lower = upper = 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// `(lower, upper)` in rad or m, `lower <= upper`.
    pub position: Option<(f64, f64)>,
    /// Maximum effort (N·m or N); `None` when the URDF leaves it unbounded.
    pub effort: Option<f64>,
    /// Maximum velocity (rad/s or m/s); `None` when the URDF leaves it unbounded.
    pub velocity: Option<f64>,
}

/// `<mimic>`: this joint's value is `multiplier · q_leader + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mimic {
    /// The joint followed.
    pub leader: JointId,
    /// Factor on the leader's value.
    pub multiplier: f64,
    /// Offset added, in rad or m.
    pub offset: f64,
}

/// A joint of the tree.
#[derive(Debug, Clone)]
pub struct Joint {
    /// Unique joint name.
    pub name: String,
    /// Type of motion.
    pub kind: JointKind,
    /// Parent link.
    pub parent: LinkId,
    /// Child link.
    pub child: LinkId,
    /// Pose of the joint frame in the parent link frame.
    pub origin: Origin,
    /// Motion axis in the joint frame, normalised (for fixed joints, whatever the file says,
    /// normalised when non-zero, else the URDF default X).
    pub axis: Unit<Vector3<f64>>,
    /// Limits of a moving joint; `None` for fixed, floating, planar and spherical joints.
    pub limits: Option<Limits>,
    /// Mimic relation, if any.
    pub mimic: Option<Mimic>,
}

/// Geometric primitive of a visual or collision element.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// Box with full side lengths (m).
    Box { size: [f64; 3] },
    /// Cylinder along the local Z axis.
    Cylinder { radius: f64, length: f64 },
    /// Capsule along the local Z axis.
    Capsule { radius: f64, length: f64 },
    /// Sphere.
    Sphere { radius: f64 },
    /// Mesh file reference; never opened.
    Mesh { filename: String, scale: [f64; 3] },
}

/// A `<visual>` element.
#[derive(Debug, Clone, PartialEq)]
pub struct Visual {
    /// Pose of the geometry in the link frame.
    pub origin: Origin,
    /// Shape.
    pub geometry: Geometry,
    /// RGBA colour in [0, 1], from the visual's material or the robot-level material it names.
    pub color: Option<[f64; 4]>,
}

/// `<inertial>`: mass properties of a link.
#[derive(Debug, Clone, PartialEq)]
pub struct Inertial {
    /// Pose of the centre-of-mass frame in the link frame.
    pub origin: Origin,
    /// Mass in kg, >= 0.
    pub mass: f64,
    /// Inertia tensor about the centre of mass, in the centre-of-mass frame (kg·m²),
    /// symmetric positive semi-definite (eigenvalues >= -1e-6·(|ixx| + |iyy| + |izz|) - 1e-12).
    pub inertia: Matrix3<f64>,
}

/// A rigid body of the tree.
#[derive(Debug, Clone)]
pub struct Link {
    /// Unique link name.
    pub name: String,
    /// Mass properties, if the URDF gives them.
    pub inertial: Option<Inertial>,
    /// Visual elements in document order.
    pub visuals: Vec<Visual>,
    /// The joint whose child this link is; `None` for the root.
    pub parent_joint: Option<JointId>,
    /// Joints whose parent this link is, in document order.
    pub child_joints: Vec<JointId>,
}

/// A validated robot: links and joints forming one tree.
#[derive(Debug, Clone)]
pub struct Robot {
    /// `<robot name>`, non-empty.
    pub name: String,
    /// Links in document order.
    pub links: Vec<Link>,
    /// Joints in document order.
    pub joints: Vec<Joint>,
    /// The root link (the one link without a parent joint).
    pub root: LinkId,
    /// Things accepted but worth telling the user (e.g. a revolute joint treated as unlimited,
    /// a mimic ignored), each starting with the element it concerns (`joint 'x': ...`).
    pub warnings: Vec<String>,
    top_down: Vec<JointId>,
    link_index: std::collections::HashMap<String, LinkId>,
    joint_index: std::collections::HashMap<String, JointId>,
}

impl Robot {
    /// Looks a link up by name.
    pub fn link_id(&self, name: &str) -> Option<LinkId> {
        self.link_index.get(name).copied()
    }

    /// Looks a joint up by name.
    pub fn joint_id(&self, name: &str) -> Option<JointId> {
        self.joint_index.get(name).copied()
    }

    /// All joints, each after the joint of its parent link (parents before children).
    pub fn joints_top_down(&self) -> &[JointId] {
        &self.top_down
    }

    /// Links with no child joint, in document order.
    pub fn leaves(&self) -> impl Iterator<Item = LinkId> + '_ {
        (0..self.links.len()).filter(|&l| self.links[l].child_joints.is_empty())
    }

    /// Joints from the root down to `link`, root first.
    pub fn path_from_root(&self, link: LinkId) -> Vec<JointId> {
        let mut path = Vec::new();
        let mut current = link;
        while let Some(j) = self.links[current].parent_joint {
            path.push(j);
            current = self.joints[j].parent;
        }
        path.reverse();
        path
    }

    /// Whether `ancestor` lies on the path from the root to `link` (a link is its own ancestor).
    pub fn is_ancestor(&self, ancestor: LinkId, link: LinkId) -> bool {
        let mut current = link;
        loop {
            if current == ancestor {
                return true;
            }
            match self.links[current].parent_joint {
                Some(j) => current = self.joints[j].parent,
                None => return false,
            }
        }
    }

    /// The joint that finally drives `joint` through mimic relations (itself if it mimics
    /// nothing), with the composed multiplier and offset: `q = m·q_leader + o`.
    pub fn mimic_source(&self, joint: JointId) -> (JointId, f64, f64) {
        let (mut j, mut m, mut o) = (joint, 1.0, 0.0);
        // Acyclic by invariant; the bound only documents that.
        for _ in 0..=self.joints.len() {
            match self.joints[j].mimic {
                Some(mimic) => {
                    o += m * mimic.offset;
                    m *= mimic.multiplier;
                    j = mimic.leader;
                }
                None => break,
            }
        }
        (j, m, o)
    }

    /// Approximate memory held by this robot, in bytes (for per-robot memory budgets).
    pub fn size_bytes(&self) -> usize {
        use std::mem::size_of;
        let links: usize = self
            .links
            .iter()
            .map(|l| {
                l.name.capacity()
                    + l.child_joints.capacity() * size_of::<JointId>()
                    + l.visuals.capacity() * size_of::<Visual>()
                    + l.visuals
                        .iter()
                        .map(|v| match &v.geometry {
                            Geometry::Mesh { filename, .. } => filename.capacity(),
                            _ => 0,
                        })
                        .sum::<usize>()
            })
            .sum();
        let joints: usize = self.joints.iter().map(|j| j.name.capacity()).sum();
        // A hash map entry: the key's String, its bytes again, the value and control bytes.
        let index_entry = size_of::<String>() + size_of::<usize>() + 8;
        let names: usize = self
            .link_index
            .keys()
            .chain(self.joint_index.keys())
            .map(String::capacity)
            .sum();
        size_of::<Robot>()
            + self.name.capacity()
            + self.links.capacity() * size_of::<Link>()
            + links
            + self.joints.capacity() * size_of::<Joint>()
            + joints
            + self
                .warnings
                .iter()
                .map(|w| w.capacity() + size_of::<String>())
                .sum::<usize>()
            + self.top_down.capacity() * size_of::<JointId>()
            + (self.link_index.capacity() + self.joint_index.capacity()) * index_entry
            + names
    }
}
