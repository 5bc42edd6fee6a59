//! Serial chains between two links of a [`Robot`], with constant transforms folded and the
//! mass each joint moves.
//!
//! A chain runs from `base` to `tip`. `base` is normally an ancestor of `tip`; it may also
//! hang off the path by fixed joints only (like UR's `base` frame, a child of `base_link`
//! rotated by π), since its pose relative to the chain is then constant.
//!
//! At construction every joint frame is rotated so that its motion axis is the local Z
//! axis (`A_i·ẑ = axis_i`); the rotation `A_i` and its inverse are folded into the
//! neighbouring constant transforms. Forward kinematics then only needs
//! `T = T·pre_i·Rz(q_i)` (or `·Tz(q_i)` for prismatic joints) per moving joint.

use std::collections::HashMap;

use nalgebra::{IsometryMatrix3, Rotation3, Translation3, Vector3};

use super::bodies::Branch;
use super::KinematicsError;
use crate::model::{JointId, JointKind, LinkId, RigidBodyInertia, Robot};

/// How a moving step of the chain moves along its (local Z) axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Rotation about local Z by the joint value (rad).
    Rotation,
    /// Translation along local Z by the joint value (m).
    Translation,
}

/// Where a step's joint value comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Source {
    /// `q[index]`.
    Independent(usize),
    /// `multiplier · q[index] + offset` (a mimic joint whose leader is on the chain).
    Mimic { index: usize, multiplier: f64, offset: f64 },
}

impl Source {
    /// The joint value for configuration `q`.
    #[inline]
    pub fn value(&self, q: &[f64]) -> f64 {
        match *self {
            Source::Independent(i) => q[i],
            Source::Mimic {
                index,
                multiplier,
                offset,
            } => multiplier * q[index] + offset,
        }
    }
}

/// Which entries of a constant rotation may differ from the identity's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RotationShape {
    Identity,
    /// Row and column 0 are those of the identity.
    AboutX,
    /// Row and column 1 are those of the identity.
    AboutY,
    /// Row and column 2 are those of the identity.
    AboutZ,
    General,
}

/// Which entries of a constant translation may be non-zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TranslationShape {
    Zero,
    AlongX,
    AlongY,
    AlongZ,
    General,
}

/// A constant transform of a chain (joint origins folded with their neighbours), with the
/// entries it has exactly 0 or 1, found once at construction.
///
/// Most URDF origins turn about one coordinate axis or none and move along one, so
/// [`FixedTransform::post_multiply`] skips the products with those entries, and a typical
/// step takes under half of the full product's multiplications. Derefs to the isometry; it
/// cannot be changed in place, so the shape always matches it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedTransform {
    transform: IsometryMatrix3<f64>,
    rotation: RotationShape,
    translation: TranslationShape,
}

impl FixedTransform {
    /// Wraps `transform`, finding its shape.
    pub fn new(transform: IsometryMatrix3<f64>) -> Self {
        let r = transform.rotation.matrix();
        // Whether row and column `k` are those of the identity.
        let plain = |k: usize| (0..3).all(|i| r[(i, k)] == f64::from(i == k) && r[(k, i)] == f64::from(i == k));
        let rotation = match (plain(0), plain(1), plain(2)) {
            (true, true, true) => RotationShape::Identity,
            (true, _, _) => RotationShape::AboutX,
            (_, true, _) => RotationShape::AboutY,
            (_, _, true) => RotationShape::AboutZ,
            _ => RotationShape::General,
        };
        let p = transform.translation.vector;
        let translation = match (p.x != 0.0, p.y != 0.0, p.z != 0.0) {
            (false, false, false) => TranslationShape::Zero,
            (true, false, false) => TranslationShape::AlongX,
            (false, true, false) => TranslationShape::AlongY,
            (false, false, true) => TranslationShape::AlongZ,
            _ => TranslationShape::General,
        };
        FixedTransform {
            transform,
            rotation,
            translation,
        }
    }

    /// `t ← t·self`. Equal to the full product bit for bit but for the sign of zeros: a
    /// skipped term is an exact zero (`t` is finite), and adding it changes nothing.
    #[inline(always)]
    pub fn post_multiply(&self, t: &mut IsometryMatrix3<f64>) {
        let p = &self.transform.translation.vector;
        let m = t.rotation.matrix();
        let moved = match self.translation {
            TranslationShape::Zero => None,
            TranslationShape::AlongX => Some(m.column(0) * p.x),
            TranslationShape::AlongY => Some(m.column(1) * p.y),
            TranslationShape::AlongZ => Some(m.column(2) * p.z),
            TranslationShape::General => Some(m * p),
        };
        if let Some(moved) = moved {
            t.translation.vector += moved;
        }
        let r = self.transform.rotation.matrix();
        // Columns `a` and `b` of `t`'s rotation mix; the third stays.
        let mix = |t: &mut IsometryMatrix3<f64>, a: usize, b: usize| {
            let m = t.rotation.matrix_mut_unchecked();
            for row in 0..3 {
                let (x, y) = (m[(row, a)], m[(row, b)]);
                m[(row, a)] = x * r[(a, a)] + y * r[(b, a)];
                m[(row, b)] = x * r[(a, b)] + y * r[(b, b)];
            }
        };
        match self.rotation {
            RotationShape::Identity => {}
            RotationShape::AboutX => mix(t, 1, 2),
            RotationShape::AboutY => mix(t, 0, 2),
            RotationShape::AboutZ => mix(t, 0, 1),
            RotationShape::General => t.rotation *= self.transform.rotation,
        }
    }
}

impl std::ops::Deref for FixedTransform {
    type Target = IsometryMatrix3<f64>;

    fn deref(&self) -> &IsometryMatrix3<f64> {
        &self.transform
    }
}

/// One moving joint of the chain with the constant transform before it.
#[derive(Debug, Clone)]
pub struct Step {
    /// Constant transform from the previous step's moving frame (or the base) to this
    /// joint's axis-aligned frame.
    pub pre: FixedTransform,
    /// Kind of motion along local Z.
    pub motion: Motion,
    /// Joint value source.
    pub source: Source,
    /// The URDF joint.
    pub joint: JointId,
    /// The mass this step's moving frame carries and no later step's, in that frame (see
    /// [`super::bodies`]).
    pub inertia: RigidBodyInertia,
}

/// A serial chain from `base` to `tip`.
#[derive(Debug, Clone)]
pub struct Chain {
    /// Base link; poses are expressed in its frame.
    pub base: LinkId,
    /// Tip link.
    pub tip: LinkId,
    /// Moving steps from base to tip (independent and mimic joints).
    pub steps: Vec<Step>,
    /// Constant transform from the last step's moving frame to the tip link frame.
    pub tail: FixedTransform,
    /// The joints that make up `q`, base to tip (moving, non-mimic).
    pub joints: Vec<JointId>,
    /// Position limits of each entry of `q` (`None` = unlimited).
    pub limits: Vec<Option<(f64, f64)>>,
    /// Whether each entry of `q` is rotational (rad) rather than prismatic (m).
    pub rotational: Vec<bool>,
    /// Moving joints off the path that chain joints drive through `<mimic>`, with what they
    /// carry; their motion does not reach the tip (see [`super::bodies`]).
    pub branches: Vec<Branch>,
}

/// A rotation taking local Z onto the unit `axis`, exact (no rounding) when the axis is a
/// coordinate axis, as most URDF axes are.
pub(super) fn align_z_to(axis: &Vector3<f64>) -> Rotation3<f64> {
    if *axis == Vector3::z() {
        return Rotation3::identity();
    }
    // New X: the coordinate axis least aligned with `axis`, made normal to it.
    let least = axis.iamin();
    let mut e = Vector3::zeros();
    e[least] = 1.0;
    let x = (e - axis * axis[least]).normalize();
    let y = axis.cross(&x);
    Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, *axis]))
}

/// The constant motion of a joint held at `value` (mimic joints whose leader is off the chain).
pub(super) fn joint_motion(kind: JointKind, axis: &Vector3<f64>, value: f64) -> IsometryMatrix3<f64> {
    match kind {
        JointKind::Revolute | JointKind::Continuous => {
            IsometryMatrix3::from_parts(Translation3::identity(), Rotation3::new(axis * value))
        }
        JointKind::Prismatic => IsometryMatrix3::from_parts(Translation3::from(axis * value), Rotation3::identity()),
        _ => IsometryMatrix3::identity(),
    }
}

impl Chain {
    /// Builds the chain from `base` to `tip`.
    ///
    /// Fails when the path from `base` up to the common ancestor has a moving joint, or when
    /// the path down to `tip` crosses a floating, planar or spherical joint.
    pub fn between(robot: &Robot, base: LinkId, tip: LinkId) -> Result<Chain, KinematicsError> {
        // Up from base to the lowest common ancestor: fixed joints only.
        let mut base_up: HashMap<LinkId, IsometryMatrix3<f64>> = HashMap::new();
        let mut lca_to_base = IsometryMatrix3::identity(); // T_link_base while walking up
        let mut link = base;
        let mut up_joints = Vec::new();
        loop {
            base_up.insert(link, lca_to_base);
            match robot.links[link].parent_joint {
                Some(j) => {
                    up_joints.push(j);
                    lca_to_base = robot.joints[j].origin.transform * lca_to_base;
                    link = robot.joints[j].parent;
                }
                None => break,
            }
        }
        // Down from the common ancestor to tip.
        let mut down = Vec::new();
        let mut link = tip;
        let lca_to_base = loop {
            if let Some(t) = base_up.get(&link) {
                break *t;
            }
            let j = robot.links[link].parent_joint.ok_or(KinematicsError::Disconnected)?;
            down.push(j);
            link = robot.joints[j].parent;
        };
        let lca = link;
        for &j in &up_joints {
            if robot.joints[j].child == lca {
                break;
            }
            if robot.joints[j].kind != JointKind::Fixed {
                return Err(KinematicsError::BaseNotAbove {
                    base: robot.links[base].name.clone(),
                    tip: robot.links[tip].name.clone(),
                    joint: robot.joints[j].name.clone(),
                });
            }
        }
        down.reverse();

        // Independent joints in chain order first, so mimic sources can refer to them.
        let mut joints = Vec::new();
        let mut index_of = HashMap::new();
        for &j in &down {
            let joint = &robot.joints[j];
            match joint.kind {
                JointKind::Floating | JointKind::Planar | JointKind::Spherical => {
                    return Err(KinematicsError::UnsupportedJoint {
                        joint: joint.name.clone(),
                        kind: joint.kind.as_str(),
                    })
                }
                JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic if joint.mimic.is_none() => {
                    index_of.insert(j, joints.len());
                    joints.push(j);
                }
                _ => {}
            }
        }

        let mut steps = Vec::new();
        let mut pending = lca_to_base.inverse();
        for &j in &down {
            let joint = &robot.joints[j];
            pending *= joint.origin.transform;
            if !joint.kind.is_single_dof() {
                continue;
            }
            let source = if joint.mimic.is_some() {
                let (leader, multiplier, offset) = robot.mimic_source(j);
                match index_of.get(&leader) {
                    Some(&index) => Source::Mimic {
                        index,
                        multiplier,
                        offset,
                    },
                    None => {
                        // The leader is not driven by this chain: it stays at zero.
                        pending *= joint_motion(joint.kind, &joint.axis, offset);
                        continue;
                    }
                }
            } else {
                Source::Independent(index_of[&j])
            };
            let align = align_z_to(&joint.axis);
            pending *= IsometryMatrix3::from_parts(Translation3::identity(), align);
            let motion = if joint.kind == JointKind::Prismatic {
                Motion::Translation
            } else {
                Motion::Rotation
            };
            steps.push(Step {
                pre: FixedTransform::new(pending),
                motion,
                source,
                joint: j,
                inertia: RigidBodyInertia::zero(),
            });
            pending = IsometryMatrix3::from_parts(Translation3::identity(), align.inverse());
        }
        let limits = joints
            .iter()
            .map(|&j| robot.joints[j].limits.and_then(|l| l.position))
            .collect();
        let rotational = joints.iter().map(|&j| robot.joints[j].kind.is_rotational()).collect();
        let mut chain = Chain {
            base,
            tip,
            steps,
            tail: FixedTransform::new(pending),
            joints,
            limits,
            rotational,
            branches: Vec::new(),
        };
        super::bodies::attach(robot, &mut chain);
        Ok(chain)
    }

    /// An upper bound of the distance from the base frame's origin to the tip's over every
    /// configuration (m): the lengths of the constant transforms' moves, plus each prismatic
    /// joint's longest travel; infinite when a prismatic joint has no limits or follows a
    /// mimic. Rotations keep lengths, so no pose of the chain is farther.
    pub fn reach_bound(&self) -> f64 {
        let moves = self
            .steps
            .iter()
            .map(|s| (*s.pre).translation.vector.norm())
            .sum::<f64>()
            + (*self.tail).translation.vector.norm();
        self.steps
            .iter()
            .filter(|s| s.motion == Motion::Translation)
            .fold(moves, |sum, s| match s.source {
                Source::Independent(i) => match self.limits[i] {
                    Some((lower, upper)) => sum + lower.abs().max(upper.abs()),
                    None => f64::INFINITY,
                },
                Source::Mimic { .. } => f64::INFINITY,
            })
    }

    /// Approximate heap and inline size in bytes, for memory budgets and cache weights.
    pub fn size_bytes(&self) -> usize {
        std::mem::size_of::<Chain>()
            + self.steps.capacity() * std::mem::size_of::<Step>()
            + self.joints.capacity() * std::mem::size_of::<JointId>()
            + self.limits.capacity() * std::mem::size_of::<Option<(f64, f64)>>()
            + self.rotational.capacity()
            + self.branches.capacity() * std::mem::size_of::<Branch>()
    }

    /// Number of entries of `q`.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The entries of `q` outside their joint's position limits: `(index, value, (lower, upper))`.
    pub fn outside_limits<'a>(&'a self, q: &'a [f64]) -> impl Iterator<Item = (usize, f64, (f64, f64))> + 'a {
        q.iter().zip(&self.limits).enumerate().filter_map(|(i, (&v, limits))| {
            limits.and_then(|(lower, upper)| (v < lower || v > upper).then_some((i, v, (lower, upper))))
        })
    }

    /// Checks that `q` has one finite value per degree of freedom.
    pub fn check_q(&self, q: &[f64]) -> Result<(), KinematicsError> {
        if q.len() != self.dof() {
            return Err(KinematicsError::DimensionMismatch {
                expected: self.dof(),
                got: q.len(),
            });
        }
        match q.iter().position(|v| !v.is_finite()) {
            Some(index) => Err(KinematicsError::NonFinite { index }),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{IsometryMatrix3, Rotation3, Translation3, Vector3};
    use proptest::prelude::*;

    use super::*;
    use crate::model::{urdf, ScanLimits};

    /// A transform as a URDF origin gives it: `rpy` with only the angles `turns` selects
    /// (0 none, 1–3 roll, pitch or yaw alone, 4 all), `xyz` with only the coordinates `moves`
    /// selects (0 none, 1–3 x, y or z alone, 4 all).
    fn origin(turns: usize, rpy: [f64; 3], moves: usize, xyz: [f64; 3]) -> IsometryMatrix3<f64> {
        let keep = |selector: usize, values: [f64; 3]| {
            let mut kept = [0.0; 3];
            for (k, value) in kept.iter_mut().enumerate() {
                if selector == 4 || selector == k + 1 {
                    *value = values[k];
                }
            }
            kept
        };
        let [roll, pitch, yaw] = keep(turns, rpy);
        IsometryMatrix3::from_parts(
            Translation3::from(Vector3::from(keep(moves, xyz))),
            Rotation3::from_euler_angles(roll, pitch, yaw),
        )
    }

    /// Any angle, and those URDFs write most: π/2, π/2 as the course cobot rounds it, −π.
    #[allow(clippy::approx_constant)]
    fn angle() -> impl Strategy<Value = f64> {
        prop_oneof![
            -4.0..4.0f64,
            Just(std::f64::consts::FRAC_PI_2),
            Just(1.57079633),
            Just(-std::f64::consts::PI)
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2048))]

        /// The shortcut products equal the full ones (`==` counts −0 and 0 as equal, the
        /// one difference allowed), for every shape an origin can have.
        #[test]
        fn post_multiply_is_the_full_product(
            turns in 0usize..5, rpy in [angle(), angle(), angle()],
            moves in 0usize..5, xyz in [-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64],
            t_rpy in [angle(), angle(), angle()], t_xyz in [-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64],
        ) {
            let transform = origin(turns, rpy, moves, xyz);
            let fixed = FixedTransform::new(transform);
            let t = origin(4, t_rpy, 4, t_xyz);
            let mut got = t;
            fixed.post_multiply(&mut got);
            let want = t * transform;
            prop_assert!(
                got.to_homogeneous() == want.to_homogeneous(),
                "{fixed:?}: {got} is not {want}"
            );
        }
    }

    /// No configuration of a fixture arm puts its tip beyond the reach bound, and some reach
    /// more than half of it (a bound, but not a loose one).
    #[test]
    fn the_reach_bound_bounds_every_pose() {
        let mut random = crate::kinematics::testing::XorShift(0x51a7_e5c0_ffee_0001);
        for (path, ends) in [
            ("tests/fixtures/ur5_robot.urdf", Some(("base_link", "tool0"))),
            ("tests/fixtures/panda.urdf", None),
            ("tests/fixtures/puma560.urdf", None),
        ] {
            let kin = crate::kinematics::testing::load(path);
            let chain = match ends {
                Some((base, tip)) => kin.chain(Some(base), Some(tip)).unwrap(),
                None => kin.default_chain().unwrap().clone(),
            };
            let bound = chain.reach_bound();
            let mut farthest = 0.0f64;
            for _ in 0..2000 {
                let q: Vec<f64> = chain
                    .limits
                    .iter()
                    .map(|l| {
                        let (lower, upper) = l.unwrap_or((-std::f64::consts::PI, std::f64::consts::PI));
                        lower + (upper - lower) * random.unit()
                    })
                    .collect();
                farthest = farthest.max(chain.tip_pose(&q).translation.vector.norm());
            }
            assert!(
                farthest <= bound && farthest > 0.5 * bound,
                "{path}: {farthest} of {bound}"
            );
        }
    }

    #[test]
    fn shapes_follow_the_exact_zeros_of_the_origins() {
        use RotationShape::{AboutX, AboutY, AboutZ, Identity};
        use TranslationShape::{AlongX, AlongY, AlongZ, Zero};
        let cases = [
            ((0, 0), (Identity, Zero)),
            ((1, 3), (AboutX, AlongZ)),
            ((2, 1), (AboutY, AlongX)),
            ((3, 2), (AboutZ, AlongY)),
            ((4, 4), (RotationShape::General, TranslationShape::General)),
        ];
        for ((turns, moves), (rotation, translation)) in cases {
            let fixed = FixedTransform::new(origin(turns, [0.3, -1.2, 2.5], moves, [0.1, -0.2, 0.3]));
            assert_eq!(
                (fixed.rotation, fixed.translation),
                (rotation, translation),
                "{turns} {moves}"
            );
        }
        // The course robot: joint origins that move along one axis (joint_3's along two),
        // three of them turned about X by a rounded π/2, and no tool offset.
        let robot = urdf::parse(include_bytes!("../store/Cobot.urdf"), &ScanLimits::default()).unwrap();
        let (base, tip) = (robot.link_id("base_link").unwrap(), robot.link_id("link_6").unwrap());
        let chain = Chain::between(&robot, base, tip).unwrap();
        let shapes: Vec<_> = chain
            .steps
            .iter()
            .map(|s| (s.pre.rotation, s.pre.translation))
            .collect();
        assert_eq!(
            shapes,
            [
                (Identity, AlongZ),
                (AboutX, AlongZ),
                (Identity, AlongX),
                (Identity, TranslationShape::General),
                (AboutX, AlongY),
                (AboutX, AlongY),
            ]
        );
        assert_eq!((chain.tail.rotation, chain.tail.translation), (Identity, Zero));
    }
}
