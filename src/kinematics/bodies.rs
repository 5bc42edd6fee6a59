//! The mass a chain moves: which bodies each moving joint carries, computed once when the
//! chain is built.
//!
//! Every link below a chain joint moves with it. A link is carried by the nearest moving
//! joint above it that the chain drives, rigidly, with every joint in between at its held
//! value: joints off the chain at zero, mimic joints following their leader (so a mimic of
//! a joint off the chain sits at its offset). Fingers, tools, links attached by fixed
//! joints, branches beyond the tip and sub-trees off intermediate links are all carried this
//! way. Links above the chain's first joint do not move and carry nothing.
//!
//! One kind of joint off the chain's path still moves: a mimic joint whose leader is a
//! chain joint (the second finger of a parallel gripper whose first finger is on the
//! chain). It becomes a [`Branch`]: a moving step that hangs off a path step, with the
//! bodies below it.

use nalgebra::{IsometryMatrix3, Translation3};

use super::chain::{align_z_to, joint_motion, Chain, FixedTransform, Motion, Source, Step};
use super::fk::{rotate_z, translate_z};
use crate::model::{JointId, RigidBodyInertia, Robot};

/// A moving joint off the chain's path, driven by a chain joint through `<mimic>`.
#[derive(Debug, Clone)]
pub struct Branch {
    /// The moving step it hangs from: an index into the chain's bodies, path steps first
    /// (`0..steps.len()`), then branches, parents always before children.
    pub parent: usize,
    /// Its motion: `pre` is from the parent step's moving frame, `source` a mimic of `q`, and
    /// `inertia` what it carries.
    pub step: Step,
}

/// Moves `frame` by a step's motion of `value` along its local Z axis.
fn move_along_z(frame: &mut IsometryMatrix3<f64>, motion: Motion, value: f64) {
    match motion {
        Motion::Rotation => rotate_z(frame, value),
        Motion::Translation => translate_z(frame, value),
    }
}

/// The value every joint holds when the chain is at `q = 0`: zero, or for a mimic joint
/// its leader's held value times its multiplier plus its offset.
fn held_values(robot: &Robot) -> Vec<f64> {
    (0..robot.joints.len())
        .map(|j| match robot.joints[j].mimic {
            Some(_) => robot.mimic_source(j).2,
            None => 0.0,
        })
        .collect()
}

/// Fills each step's `inertia` and the chain's `branches` (see the module documentation).
pub(super) fn attach(robot: &Robot, chain: &mut Chain) {
    let held = held_values(robot);
    // Every link's pose in the root frame at the held configuration.
    let mut root_pose = vec![IsometryMatrix3::identity(); robot.links.len()];
    for &j in robot.joints_top_down() {
        let joint = &robot.joints[j];
        root_pose[joint.child] =
            root_pose[joint.parent] * joint.origin.transform * joint_motion(joint.kind, &joint.axis, held[j]);
    }
    // Each path step's moving frame at q = 0, in the root frame.
    let zeros = vec![0.0; chain.dof()];
    let mut frame = root_pose[chain.base];
    let mut frames = Vec::with_capacity(chain.steps.len());
    for step in &chain.steps {
        frame *= *step.pre;
        move_along_z(&mut frame, step.motion, step.source.value(&zeros));
        frames.push(frame);
    }
    let step_of: std::collections::HashMap<JointId, usize> =
        chain.steps.iter().enumerate().map(|(k, s)| (s.joint, k)).collect();
    let q_index: std::collections::HashMap<JointId, usize> =
        chain.joints.iter().enumerate().map(|(i, &j)| (j, i)).collect();

    // The body carrying each link, top down.
    let mut carrier: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut branches = Vec::new();
    for &j in robot.joints_top_down() {
        let joint = &robot.joints[j];
        let above = carrier[joint.parent];
        carrier[joint.child] = if let Some(&k) = step_of.get(&j) {
            Some(k)
        } else if let (Some(parent), Some(_)) = (above, joint.mimic.filter(|_| joint.kind.is_single_dof())) {
            let (leader, multiplier, offset) = robot.mimic_source(j);
            match q_index.get(&leader) {
                Some(&index) => {
                    let align = IsometryMatrix3::from_parts(Translation3::identity(), align_z_to(&joint.axis));
                    let joint_frame = root_pose[joint.parent] * joint.origin.transform * align;
                    let motion = if joint.kind.is_rotational() {
                        Motion::Rotation
                    } else {
                        Motion::Translation
                    };
                    let mut moving = joint_frame;
                    move_along_z(&mut moving, motion, offset);
                    branches.push(Branch {
                        parent,
                        step: Step {
                            pre: FixedTransform::new(frames[parent].inverse() * joint_frame),
                            motion,
                            source: Source::Mimic {
                                index,
                                multiplier,
                                offset,
                            },
                            joint: j,
                            inertia: RigidBodyInertia::zero(),
                        },
                    });
                    frames.push(moving);
                    Some(frames.len() - 1)
                }
                None => above,
            }
        } else {
            above
        };
    }

    let path = chain.steps.len();
    for (l, link) in robot.links.iter().enumerate() {
        let (Some(inertial), Some(body)) = (&link.inertial, carrier[l]) else {
            continue;
        };
        let in_frame = frames[body].inverse() * root_pose[l];
        let inertia = RigidBodyInertia::from_inertial(inertial).transformed(&in_frame);
        match body.checked_sub(path) {
            None => chain.steps[body].inertia += inertia,
            Some(b) => branches[b].step.inertia += inertia,
        }
    }
    chain.branches = branches;
}
