//! Dynamics checked three ways: textbook closed forms for small arms, an independent
//! Lagrangian reference (written here from the link tree, not from the chain's steps), and
//! the identities that tie the algorithms together, on the fixtures' real robots.

use std::f64::consts::PI;

use nalgebra::{DMatrix, DVector, IsometryMatrix3, Matrix3, Rotation3, Translation3, Vector3};
use proptest::prelude::*;

use super::*;
use crate::kinematics::testing::{load, XorShift};
use crate::kinematics::RobotKinematics;
use crate::model::{urdf, JointKind, Robot, ScanLimits};

fn parse(text: &str) -> RobotKinematics {
    RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).unwrap())
}

const G: f64 = 9.81;

fn gravity_z() -> Vector3<f64> {
    Vector3::from(STANDARD_GRAVITY)
}

/// All five answers at one state.
struct Answers {
    tau: Vec<f64>,
    gravity: Vec<f64>,
    nle: Vec<f64>,
    mass: DMatrix<f64>,
}

fn answers(d: &Dynamics, q: &[f64], qd: &[f64], qdd: &[f64]) -> Answers {
    let n = d.chain.dof();
    let mut data = Data::new(d.chain);
    let (mut tau, mut gravity, mut nle) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    rnea(
        d,
        &mut data,
        JointState {
            q,
            qd: Some(qd),
            qdd: Some(qdd),
        },
        &mut tau,
    );
    gravity_torques(d, &mut data, q, &mut gravity);
    nonlinear_effects(d, &mut data, q, qd, &mut nle);
    crba(d, &mut data, q);
    Answers {
        tau,
        gravity,
        nle,
        mass: data.mass_matrix.clone(),
    }
}

fn assert_close(got: &[f64], want: &[f64], tolerance: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    let scale = want.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= tolerance * scale,
            "{what}[{i}]: {g} vs {w} (difference {:e}, scale {scale})",
            (g - w).abs()
        );
    }
}

// ---------------------------------------------------------------------------------------
// Closed forms.

/// A pendulum: one revolute joint about +Y, its link's centre of mass `l` along X.
fn pendulum(mass: f64, l: f64, iyy: f64) -> String {
    format!(
        r#"<robot name="pendulum">
          <link name="base"/>
          <link name="arm"><inertial><origin xyz="{l} 0 0"/><mass value="{mass}"/>
            <inertia ixx="0.01" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="0.02"/></inertial></link>
          <joint name="swing" type="continuous"><parent link="base"/><child link="arm"/>
            <origin xyz="0 0 1"/><axis xyz="0 1 0"/></joint>
        </robot>"#
    )
}

#[test]
fn a_pendulum_matches_its_lagrangian() {
    let (m, l, iyy) = (2.0, 0.7, 0.05);
    let kin = parse(&pendulum(m, l, iyy));
    let chain = kin.chain(None, Some("arm")).unwrap();
    let d = Dynamics::new(&chain, gravity_z(), None);
    for &(q, qd, qdd) in &[(0.3, 1.2, -0.4), (-2.0, -0.5, 3.0), (PI / 2.0, 0.0, 0.0)] {
        // Rotating by q about +Y takes X to (cos q, 0, −sin q): height −l·sin q.
        let want = (iyy + m * l * l) * qdd - m * G * l * q.cos();
        let a = answers(&d, &[q], &[qd], &[qdd]);
        assert_close(&a.tau, &[want], 1e-12, "tau");
        assert_close(&a.gravity, &[-m * G * l * q.cos()], 1e-12, "gravity");
        assert_close(a.mass.as_slice(), &[iyy + m * l * l], 1e-12, "M");
    }
}

/// A planar two-link arm in the XY plane (joint axes +Z), links along X.
fn two_link(m1: f64, m2: f64, l1: f64, c1: f64, c2: f64, i1: f64, i2: f64) -> String {
    format!(
        r#"<robot name="planar">
          <link name="base"/>
          <link name="upper"><inertial><origin xyz="{c1} 0 0"/><mass value="{m1}"/>
            <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="{i1}"/></inertial></link>
          <link name="fore"><inertial><origin xyz="{c2} 0 0"/><mass value="{m2}"/>
            <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="{i2}"/></inertial></link>
          <joint name="shoulder" type="continuous"><parent link="base"/><child link="upper"/>
            <axis xyz="0 0 1"/></joint>
          <joint name="elbow" type="continuous"><parent link="upper"/><child link="fore"/>
            <origin xyz="{l1} 0 0"/><axis xyz="0 0 1"/></joint>
        </robot>"#
    )
}

#[test]
fn a_planar_two_link_arm_matches_the_textbook_expressions() {
    let (m1, m2, l1, c1, c2, i1, i2) = (1.5, 0.8, 0.6, 0.25, 0.3, 0.04, 0.02);
    let kin = parse(&two_link(m1, m2, l1, c1, c2, i1, i2));
    let chain = kin.chain(None, Some("fore")).unwrap();
    // Gravity along −Y, in the plane of motion.
    let d = Dynamics::new(&chain, Vector3::new(0.0, -G, 0.0), None);
    let states: [([f64; 2], [f64; 2], [f64; 2]); 2] = [
        ([0.4, -1.1], [0.7, 1.9], [-0.3, 2.2]),
        ([2.5, 0.9], [-1.4, 0.2], [1.0, -0.6]),
    ];
    for (q, qd, qdd) in states {
        let (s2, c2q) = (q[1].sin(), q[1].cos());
        let m11 = i1 + i2 + m1 * c1 * c1 + m2 * (l1 * l1 + c2 * c2 + 2.0 * l1 * c2 * c2q);
        let m12 = i2 + m2 * (c2 * c2 + l1 * c2 * c2q);
        let m22 = i2 + m2 * c2 * c2;
        let k = m2 * l1 * c2 * s2;
        let g1 = (m1 * c1 + m2 * l1) * G * q[0].cos() + m2 * c2 * G * (q[0] + q[1]).cos();
        let g2 = m2 * c2 * G * (q[0] + q[1]).cos();
        let tau1 = m11 * qdd[0] + m12 * qdd[1] - k * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]) + g1;
        let tau2 = m12 * qdd[0] + m22 * qdd[1] + k * qd[0] * qd[0] + g2;
        let a = answers(&d, &q, &qd, &qdd);
        assert_close(&a.tau, &[tau1, tau2], 1e-12, "tau");
        assert_close(&a.gravity, &[g1, g2], 1e-12, "gravity");
        assert_close(a.mass.as_slice(), &[m11, m12, m12, m22], 1e-12, "M");
    }
}

#[test]
fn a_prismatic_joint_lifts_its_mass_against_gravity() {
    let text = r#"<robot name="lift">
      <link name="base"/>
      <link name="carriage"><inertial><origin xyz="0.1 0.2 0.3" rpy="0.3 0.2 0.1"/><mass value="4"/>
        <inertia ixx="0.1" ixy="0.01" ixz="0" iyy="0.2" iyz="0" izz="0.3"/></inertial></link>
      <joint name="z" type="prismatic"><parent link="base"/><child link="carriage"/>
        <origin rpy="0 0 0.7"/><axis xyz="0 0 1"/><limit lower="0" upper="1" effort="100" velocity="1"/></joint>
    </robot>"#;
    let kin = parse(text);
    let chain = kin.chain(None, Some("carriage")).unwrap();
    let d = Dynamics::new(&chain, gravity_z(), None);
    let a = answers(&d, &[0.4], &[0.8], &[1.5]);
    assert_close(&a.tau, &[4.0 * (1.5 + G)], 1e-12, "tau");
    assert_close(&a.gravity, &[4.0 * G], 1e-12, "gravity");
    assert_close(a.mass.as_slice(), &[4.0], 1e-12, "M");
}

const COBOT: &str = include_str!("../store/Cobot.urdf");

#[test]
fn a_payload_is_the_same_body_added_to_the_urdf() {
    let (mass, com) = (1.7, Vector3::new(0.01, -0.02, 0.05));
    let inertia = Matrix3::new(0.02, 0.001, -0.002, 0.001, 0.03, 0.0015, -0.002, 0.0015, 0.025);
    // The same body as a link on a fixed joint at the tip, its inertial frame rotated.
    let rpy = [0.4, -0.3, 1.2];
    let r = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
    let local = r.matrix().transpose() * inertia * r.matrix();
    let extra = format!(
        r#"<link name="payload"><inertial><origin xyz="{} {} {}" rpy="{} {} {}"/><mass value="{mass}"/>
            <inertia ixx="{:e}" ixy="{:e}" ixz="{:e}" iyy="{:e}" iyz="{:e}" izz="{:e}"/></inertial></link>
          <joint name="grip" type="fixed"><parent link="link_6"/><child link="payload"/></joint>
        </robot>"#,
        com.x,
        com.y,
        com.z,
        rpy[0],
        rpy[1],
        rpy[2],
        local[(0, 0)],
        local[(0, 1)],
        local[(0, 2)],
        local[(1, 1)],
        local[(1, 2)],
        local[(2, 2)]
    );
    let with_link = parse(&COBOT.replace("</robot>", &extra));
    let plain = parse(COBOT);
    let chain_a = plain.chain(None, Some("link_6")).unwrap();
    let chain_b = with_link.chain(None, Some("link_6")).unwrap();
    let payload = Payload { mass, com, inertia };
    let a = Dynamics::new(&chain_a, gravity_z(), Some(&payload));
    let b = Dynamics::new(&chain_b, gravity_z(), None);
    let (q, qd, qdd) = (
        [0.5, 1.0, -0.8, 0.2, -0.4, 0.6],
        [0.3, -0.2, 0.5, 1.0, -0.7, 0.4],
        [1.0; 6],
    );
    let (x, y) = (answers(&a, &q, &qd, &qdd), answers(&b, &q, &qd, &qdd));
    assert_close(&x.tau, &y.tau, 1e-12, "tau");
    assert_close(x.mass.as_slice(), y.mass.as_slice(), 1e-12, "M");
    // And the payload matters.
    let bare = answers(&Dynamics::new(&chain_a, gravity_z(), None), &q, &qd, &qdd);
    assert!((bare.tau[1] - x.tau[1]).abs() > 1.0);
}

#[test]
fn a_chain_without_mass_is_told_apart_and_forward_dynamics_names_the_singular_joint() {
    let text = r#"<robot name="ghost"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
      <joint name="j2" type="continuous"><parent link="b"/><child link="c"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/></joint>
    </robot>"#;
    let kin = parse(text);
    let chain = kin.chain(None, Some("c")).unwrap();
    let d = Dynamics::new(&chain, gravity_z(), None);
    assert!(!d.moves_mass());
    let mut data = Data::new(&chain);
    let mut qdd = [0.0; 2];
    assert_eq!(
        forward_dynamics(&d, &mut data, &[0.0; 2], &[0.0; 2], &[1.0; 2], &mut qdd),
        Err(DynamicsError::SingularMassMatrix {
            index: 0,
            moves_nothing: true
        })
    );
    // Mass on the first link only: the second joint moves nothing.
    let text = text.replace(
        r#"<link name="b"/>"#,
        r#"<link name="b"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>"#,
    );
    let kin = parse(&text);
    let chain = kin.chain(None, Some("c")).unwrap();
    let d = Dynamics::new(&chain, gravity_z(), None);
    assert!(d.moves_mass());
    let mut data = Data::new(&chain);
    assert_eq!(
        forward_dynamics(&d, &mut data, &[0.0; 2], &[0.0; 2], &[1.0; 2], &mut qdd),
        Err(DynamicsError::SingularMassMatrix {
            index: 1,
            moves_nothing: true
        })
    );
    // Two coaxial joints with nothing between them: the second moves mass, but only as the
    // first does, so M is singular without any joint being massless.
    let coaxial = r#"<robot name="coaxial"><link name="a"/><link name="b"/>
      <link name="c"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
      <joint name="j1" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
      <joint name="j2" type="continuous"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/></joint>
    </robot>"#;
    let coaxial = parse(coaxial);
    let chain2 = coaxial.chain(None, Some("c")).unwrap();
    let d2 = Dynamics::new(&chain2, gravity_z(), None);
    let mut data2 = Data::new(&chain2);
    assert_eq!(
        forward_dynamics(&d2, &mut data2, &[0.3, -0.2], &[0.0; 2], &[1.0; 2], &mut qdd),
        Err(DynamicsError::SingularMassMatrix {
            index: 1,
            moves_nothing: false
        })
    );
    // ABA finds the same joints on the first two chains; on the coaxial pair it names the
    // first joint (with the second free, the first moves nothing), where Cholesky, which
    // eliminates from the base, names the second.
    let d1 = Dynamics::new(&chain, gravity_z(), None);
    assert_eq!(
        aba(&d1, &mut data, &[0.0; 2], &[0.0; 2], &[1.0; 2], &mut qdd),
        Err(DynamicsError::SingularMassMatrix {
            index: 1,
            moves_nothing: true
        })
    );
    assert_eq!(
        aba(&d2, &mut data2, &[0.3, -0.2], &[0.0; 2], &[1.0; 2], &mut qdd),
        Err(DynamicsError::SingularMassMatrix {
            index: 0,
            moves_nothing: false
        })
    );
    // A payload on the tip makes it determined again.
    let payload = Payload {
        mass: 0.5,
        com: Vector3::new(0.1, 0.0, 0.0),
        inertia: Matrix3::identity() * 1e-3,
    };
    let d = Dynamics::new(&chain, gravity_z(), Some(&payload));
    assert!(forward_dynamics(&d, &mut data, &[0.0; 2], &[0.0; 2], &[1.0; 2], &mut qdd).is_ok());
}

// ---------------------------------------------------------------------------------------
// An independent reference: the Lagrangian from the link tree.

/// Dynamics computed from the robot's link tree without the chain's steps: link poses by
/// walking every joint (Rodrigues rotations on the URDF axes), each link's Jacobian from the
/// joint axes above it, `M = Σ m·Jᵥᵀ·Jᵥ + Jωᵀ·I·Jω`, `g = −Σ m·Jᵥᵀ·g`, and the
/// velocity terms from the Lagrangian, `c = Ṁ·q̇ − ½·∂(q̇ᵀ·M·q̇)/∂q`, by Richardson-extrapolated
/// central differences of `M`.
struct Lagrangian<'a> {
    robot: &'a Robot,
    chain: &'a Chain,
    gravity: Vector3<f64>,
}

impl Lagrangian<'_> {
    /// Every joint's value: chain joints from `q`, mimic joints from their final leader
    /// (zero off the chain), the rest zero.
    fn values(&self, q: &[f64]) -> Vec<f64> {
        let driven = |j: usize| self.chain.joints.iter().position(|&c| c == j).map(|i| q[i]);
        (0..self.robot.joints.len())
            .map(|j| {
                let (leader, m, o) = self.robot.mimic_source(j);
                if leader == j {
                    driven(j).unwrap_or(0.0)
                } else {
                    m * driven(leader).unwrap_or(0.0) + o
                }
            })
            .collect()
    }

    /// Which entry of `q` drives joint `j`, and by what factor.
    fn driver(&self, j: usize) -> Option<(usize, f64)> {
        let (leader, m, _) = self.robot.mimic_source(j);
        let index = self.chain.joints.iter().position(|&c| c == leader)?;
        Some((index, m))
    }

    /// Link poses in the root frame, and joint frames (the joint's origin in its parent).
    fn poses(&self, q: &[f64]) -> (Vec<IsometryMatrix3<f64>>, Vec<IsometryMatrix3<f64>>) {
        let values = self.values(q);
        let mut links = vec![IsometryMatrix3::identity(); self.robot.links.len()];
        let mut joints = vec![IsometryMatrix3::identity(); self.robot.joints.len()];
        for &j in self.robot.joints_top_down() {
            let joint = &self.robot.joints[j];
            let frame = links[joint.parent] * joint.origin.transform;
            let axis = joint.axis.into_inner();
            let motion = match joint.kind {
                JointKind::Revolute | JointKind::Continuous => {
                    IsometryMatrix3::from_parts(Translation3::identity(), Rotation3::new(axis * values[j]))
                }
                JointKind::Prismatic => {
                    IsometryMatrix3::from_parts(Translation3::from(axis * values[j]), Rotation3::identity())
                }
                _ => IsometryMatrix3::identity(),
            };
            joints[j] = frame;
            links[joint.child] = frame * motion;
        }
        (links, joints)
    }

    /// For each link with mass: its mass, centre of mass and inertia (world), and the
    /// Jacobians of its centre of mass and of its angular velocity (3×n each).
    #[allow(clippy::type_complexity)]
    fn link_jacobians(&self, q: &[f64]) -> Vec<(f64, Vector3<f64>, Matrix3<f64>, DMatrix<f64>, DMatrix<f64>)> {
        let (links, joints) = self.poses(q);
        let n = self.chain.dof();
        let mut out = Vec::new();
        for (l, link) in self.robot.links.iter().enumerate() {
            let Some(inertial) = &link.inertial else { continue };
            let frame = links[l] * inertial.origin.transform;
            let c = frame.translation.vector;
            let r = frame.rotation.matrix();
            let inertia = r * inertial.inertia * r.transpose();
            let (mut jv, mut jw) = (DMatrix::zeros(3, n), DMatrix::zeros(3, n));
            for j in self.robot.path_from_root(l) {
                let Some((k, factor)) = self.driver(j) else { continue };
                let joint = &self.robot.joints[j];
                let z = joints[j].rotation * joint.axis.into_inner();
                let p = joints[j].translation.vector;
                let (v, w) = if joint.kind == JointKind::Prismatic {
                    (z, Vector3::zeros())
                } else {
                    (z.cross(&(c - p)), z)
                };
                for a in 0..3 {
                    jv[(a, k)] += factor * v[a];
                    jw[(a, k)] += factor * w[a];
                }
            }
            out.push((inertial.mass, c, inertia, jv, jw));
        }
        out
    }

    /// Gravity in the root frame.
    fn root_gravity(&self, q: &[f64]) -> Vector3<f64> {
        let (links, _) = self.poses(q);
        links[self.chain.base].rotation * self.gravity
    }

    fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64> {
        let n = self.chain.dof();
        let mut m = DMatrix::zeros(n, n);
        for (mass, _, inertia, jv, jw) in self.link_jacobians(q) {
            m += jv.transpose() * &jv * mass + jw.transpose() * inertia * &jw;
        }
        m
    }

    fn gravity_torques(&self, q: &[f64]) -> DVector<f64> {
        let g = self.root_gravity(q);
        let mut out = DVector::zeros(self.chain.dof());
        for (mass, _, _, jv, _) in self.link_jacobians(q) {
            out -= jv.transpose() * g * mass;
        }
        out
    }

    /// `d/dε f(x + ε·dir)` at 0, to O(h⁴).
    fn derivative(f: impl Fn(&[f64]) -> DMatrix<f64>, x: &[f64], dir: &[f64]) -> DMatrix<f64> {
        let at = |e: f64| f(&x.iter().zip(dir).map(|(a, b)| a + e * b).collect::<Vec<_>>());
        let central = |h: f64| (at(h) - at(-h)) / (2.0 * h);
        let h = 1e-3;
        (central(h / 2.0) * 4.0 - central(h)) / 3.0
    }

    fn inverse_dynamics(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> Vec<f64> {
        let n = self.chain.dof();
        let v = DVector::from_column_slice(qd);
        let m_dot = Self::derivative(|x| self.mass_matrix(x), q, qd);
        let mut c = &m_dot * &v;
        for k in 0..n {
            let mut e = vec![0.0; n];
            e[k] = 1.0;
            let dm = Self::derivative(|x| self.mass_matrix(x), q, &e);
            c[k] -= 0.5 * (v.transpose() * dm * &v)[0];
        }
        let tau = self.mass_matrix(q) * DVector::from_column_slice(qdd) + c + self.gravity_torques(q);
        tau.iter().copied().collect()
    }
}

impl XorShift {
    /// A reproducible state, joint values within the limits.
    fn state(&mut self, chain: &Chain) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let q = chain
            .limits
            .iter()
            .map(|l| match l {
                Some((lo, hi)) => lo + (hi - lo) * (0.1 + 0.8 * self.unit()),
                None => PI * (2.0 * self.unit() - 1.0),
            })
            .collect();
        let mut rates = || (0..chain.dof()).map(|_| 4.0 * self.unit() - 2.0).collect::<Vec<_>>();
        (q, rates(), rates())
    }
}

/// Chains of the fixtures: (file, base, tip). Base not the root, tips with bodies hanging
/// beyond them, a prismatic joint with a mimic branch (Panda's fingers).
const CHAINS: [(&str, Option<&str>, &str); 8] = [
    ("src/store/Cobot.urdf", None, "link_6"),
    ("src/store/Cobot.urdf", Some("link_1"), "link_6"),
    ("tests/fixtures/ur5_robot.urdf", None, "tool0"),
    ("tests/fixtures/ur5_robot.urdf", None, "forearm_link"),
    ("tests/fixtures/panda.urdf", None, "panda_link8"),
    ("tests/fixtures/panda.urdf", None, "panda_leftfinger"),
    ("tests/fixtures/panda.urdf", Some("panda_link2"), "panda_hand"),
    ("tests/fixtures/irb120.urdf", None, "link_6"),
];

fn each_chain(mut check: impl FnMut(&str, &Robot, &Chain)) {
    for (file, base, tip) in CHAINS {
        let kin = load(file);
        let chain = kin.chain(base, Some(tip)).unwrap();
        check(&format!("{file} {base:?}→{tip}"), kin.robot(), &chain);
    }
}

#[test]
fn every_fixture_chain_agrees_with_the_lagrangian_reference() {
    let mut rng = XorShift(0x9e37_79b9_7f4a_7c15);
    let gravities = [gravity_z(), Vector3::new(1.0, -2.0, -9.0)];
    each_chain(|name, robot, chain| {
        for gravity in gravities {
            let reference = Lagrangian { robot, chain, gravity };
            let d = Dynamics::new(chain, gravity, None);
            assert!(d.moves_mass(), "{name}");
            for _ in 0..3 {
                let (q, qd, qdd) = rng.state(chain);
                let a = answers(&d, &q, &qd, &qdd);
                let m = reference.mass_matrix(&q);
                assert_close(a.mass.as_slice(), m.as_slice(), 1e-12, &format!("{name} M"));
                let g: Vec<f64> = reference.gravity_torques(&q).iter().copied().collect();
                assert_close(&a.gravity, &g, 1e-12, &format!("{name} g"));
                let tau = reference.inverse_dynamics(&q, &qd, &qdd);
                assert_close(&a.tau, &tau, 1e-9, &format!("{name} tau"));
            }
        }
    });
}

#[test]
fn the_panda_finger_chain_moves_the_mimicking_finger_too() {
    let kin = load("tests/fixtures/panda.urdf");
    let chain = kin.chain(None, Some("panda_leftfinger")).unwrap();
    assert_eq!(
        chain.branches.len(),
        1,
        "panda_finger_joint2 follows panda_finger_joint1"
    );
    assert!(chain.branches[0].step.inertia.mass > 0.0);
    // Closing both fingers along ±Y: the finger entry of M is both fingers' mass.
    let d = Dynamics::new(&chain, gravity_z(), None);
    let a = answers(&d, &[0.0; 8], &[0.0; 8], &[0.0; 8]);
    let fingers: f64 = ["panda_leftfinger", "panda_rightfinger"]
        .iter()
        .map(|n| {
            kin.robot().links[kin.robot().link_id(n).unwrap()]
                .inertial
                .as_ref()
                .unwrap()
                .mass
        })
        .sum();
    assert!(
        (a.mass[(7, 7)] - fingers).abs() < 1e-12,
        "{} vs {fingers}",
        a.mass[(7, 7)]
    );
}

/// `rnea(q, 0, 0) = g`, `M` symmetric positive definite, `rnea = M·q̈ + h`, `fd(rnea) = q̈`,
/// `T = ½·q̇ᵀ·M·q̇`.
fn check_identities(name: &str, chain: &Chain, q: &[f64], qd: &[f64], qdd: &[f64]) {
    let n = chain.dof();
    let d = Dynamics::new(chain, gravity_z(), None);
    let a = answers(&d, q, qd, qdd);
    let mut data = Data::new(chain);
    let mut at_rest = vec![0.0; n];
    rnea(
        &d,
        &mut data,
        JointState {
            q,
            qd: Some(&vec![0.0; n]),
            qdd: Some(&vec![0.0; n]),
        },
        &mut at_rest,
    );
    assert_close(&at_rest, &a.gravity, 1e-12, &format!("{name} rnea(q, 0, 0) = g"));
    assert_close(
        a.mass.as_slice(),
        a.mass.transpose().as_slice(),
        0.0,
        &format!("{name} M symmetric"),
    );
    assert!(a.mass.clone().cholesky().is_some(), "{name}: M not positive definite");
    let m_qdd = &a.mass * DVector::from_column_slice(qdd);
    let sum: Vec<f64> = m_qdd.iter().zip(&a.nle).map(|(x, h)| x + h).collect();
    assert_close(&a.tau, &sum, 1e-12, &format!("{name} rnea = M·q̈ + h"));
    let mut back = vec![0.0; n];
    forward_dynamics(&d, &mut data, q, qd, &a.tau, &mut back).unwrap();
    assert_close(&back, qdd, 1e-9, &format!("{name} fd(rnea) = q̈"));
    // Both routes, each on its own: ABA wherever no joint is a mimic, CRBA and Cholesky
    // everywhere.
    let mut by_crba = vec![0.0; n];
    forward_dynamics_crba(&d, &mut data, q, qd, &a.tau, &mut by_crba).unwrap();
    assert_close(&by_crba, qdd, 1e-9, &format!("{name} CRBA route: fd(rnea) = q̈"));
    let mimics = chain.branches.len()
        + chain
            .steps
            .iter()
            .filter(|s| matches!(s.source, Source::Mimic { .. }))
            .count();
    assert_eq!(aba::applies(&d), mimics == 0, "{name}");
    if mimics == 0 {
        let mut by_aba = vec![f64::NAN; n];
        aba(&d, &mut data, q, qd, &a.tau, &mut by_aba).unwrap();
        assert_close(&by_aba, qdd, 1e-9, &format!("{name} ABA: fd(rnea) = q̈"));
        assert_close(&by_aba, &by_crba, 1e-9, &format!("{name} ABA = CRBA route"));
    }
    let v = DVector::from_column_slice(qd);
    let kinetic = 0.5 * (v.transpose() * &a.mass * &v)[0];
    let t = kinetic_energy(&d, &mut data, q, qd);
    assert!(
        (t - kinetic).abs() <= 1e-12 * kinetic.max(1.0),
        "{name}: T {t} vs {kinetic}"
    );
}

#[test]
fn identities_hold_on_every_fixture_chain() {
    let mut rng = XorShift(12345);
    each_chain(|name, _, chain| {
        for _ in 0..20 {
            let (q, qd, qdd) = rng.state(chain);
            check_identities(name, chain, &q, &qd, &qdd);
        }
    });
}

#[test]
fn power_balances_the_rate_of_energy_along_a_trajectory() {
    // τ·q̇ = d/dt (T + V) for any motion, without friction.
    each_chain(|name, _, chain| {
        let n = chain.dof();
        let d = Dynamics::new(chain, gravity_z(), None);
        let mut data = Data::new(chain);
        // q_i(t) = a_i·sin(ω_i·t + φ_i), within ±1 of the middle of the limits.
        let middle: Vec<f64> = chain
            .limits
            .iter()
            .map(|l| l.map_or(0.0, |(lo, hi)| 0.5 * (lo + hi)))
            .collect();
        let amplitude: Vec<f64> = chain
            .limits
            .iter()
            .map(|l| l.map_or(1.0, |(lo, hi)| (0.4 * (hi - lo)).min(1.0)))
            .collect();
        let at = |t: f64, order: u32| -> Vec<f64> {
            (0..n)
                .map(|i| {
                    let (w, phase) = (1.0 + 0.37 * i as f64, 0.5 * i as f64);
                    let x = w * t + phase;
                    let a = amplitude[i];
                    match order {
                        0 => middle[i] + a * x.sin(),
                        1 => a * w * x.cos(),
                        _ => -a * w * w * x.sin(),
                    }
                })
                .collect()
        };
        let mut energy = |t: f64| {
            let (q, qd) = (at(t, 0), at(t, 1));
            kinetic_energy(&d, &mut data, &q, &qd) + potential_energy(&d, &mut data, &q)
        };
        // Central differences, Richardson-extrapolated: O(h⁴).
        let mut rate_at = |t: f64| {
            let mut central = |h: f64| (energy(t + h) - energy(t - h)) / (2.0 * h);
            let (coarse, fine) = (central(1e-3), central(5e-4));
            (4.0 * fine - coarse) / 3.0
        };
        let rates: Vec<f64> = (0..10).map(|k| rate_at(0.3 * k as f64)).collect();
        for (k, rate) in rates.iter().enumerate() {
            let t = 0.3 * k as f64;
            let (q, qd, qdd) = (at(t, 0), at(t, 1), at(t, 2));
            let mut tau = vec![0.0; n];
            rnea(
                &d,
                &mut data,
                JointState {
                    q: &q,
                    qd: Some(&qd),
                    qdd: Some(&qdd),
                },
                &mut tau,
            );
            let power: f64 = tau.iter().zip(&qd).map(|(a, b)| a * b).sum();
            assert!(
                (power - rate).abs() <= 1e-8 * power.abs().max(1.0),
                "{name} t={t}: power {power} vs dE/dt {rate}"
            );
        }
    });
}

/// An arm with axes off the coordinate axes, tilted origins, a prismatic joint between
/// revolute ones and a fixed tool: ABA, the CRBA route and RNEA agree, with a payload too.
const TILTED: &str = r#"<robot name="tilted">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.1 0.02 0.3" rpy="0.2 0 0.1"/><mass value="3"/>
    <inertia ixx="0.05" ixy="0.001" ixz="0" iyy="0.04" iyz="0.002" izz="0.03"/></inertial></link>
  <link name="b"><inertial><origin xyz="0 0.05 0.2"/><mass value="2"/>
    <inertia ixx="0.02" ixy="0" ixz="0.001" iyy="0.03" iyz="0" izz="0.01"/></inertial></link>
  <link name="c"><inertial><origin xyz="0.15 0 0"/><mass value="1.2"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.008"/></inertial></link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.2" rpy="0.1 -0.2 0.3"/><axis xyz="0 0.6 0.8"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="0.1 0 0.4" rpy="0 0.5 0"/><axis xyz="1 0 0"/><limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="j3" type="continuous"><parent link="b"/><child link="c"/>
    <origin xyz="0 0.1 0.3" rpy="-0.4 0 0.2"/><axis xyz="0.48 0.6 0.64"/></joint>
  <joint name="t" type="fixed"><parent link="c"/><child link="tool"/><origin xyz="0.2 0 0" rpy="0 0 1"/></joint>
</robot>"#;

#[test]
fn aba_agrees_with_the_crba_route_and_rnea_on_a_tilted_arm_with_a_prismatic_joint() {
    let kin = parse(TILTED);
    let chain = kin.chain(None, Some("tool")).unwrap();
    let payload = Payload {
        mass: 0.7,
        com: Vector3::new(0.05, -0.02, 0.1),
        inertia: Matrix3::new(2e-3, 1e-4, 0.0, 1e-4, 3e-3, 0.0, 0.0, 0.0, 1e-3),
    };
    let mut rng = XorShift(0x5eed);
    for payload in [None, Some(&payload)] {
        for gravity in [gravity_z(), Vector3::new(2.0, 1.0, -9.0)] {
            let d = Dynamics::new(&chain, gravity, payload);
            assert!(aba::applies(&d));
            let mut data = Data::new(&chain);
            for _ in 0..50 {
                let (q, qd, tau) = rng.state(&chain);
                let tau: Vec<f64> = tau.iter().map(|t| 5.0 * t).collect();
                let (mut x, mut y) = (vec![0.0; 3], vec![0.0; 3]);
                aba(&d, &mut data, &q, &qd, &tau, &mut x).unwrap();
                forward_dynamics_crba(&d, &mut data, &q, &qd, &tau, &mut y).unwrap();
                assert_close(&x, &y, 1e-9, "ABA vs CRBA route");
                let mut back = vec![0.0; 3];
                let state = JointState {
                    q: &q,
                    qd: Some(&qd),
                    qdd: Some(&x),
                };
                rnea(&d, &mut data, state, &mut back);
                assert_close(&back, &tau, 1e-9, "rnea(ABA's q̈) = τ");
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn identities_hold_for_random_states_of_the_course_cobot(
        q in proptest::array::uniform6(-PI..PI),
        qd in proptest::array::uniform6(-3.0..3.0f64),
        qdd in proptest::array::uniform6(-10.0..10.0f64),
    ) {
        let kin = parse(COBOT);
        let chain = kin.default_chain().unwrap();
        check_identities("cobot", chain, &q, &qd, &qdd);
    }

    #[test]
    fn identities_hold_for_random_states_of_the_panda_fingers(
        arm in proptest::array::uniform7(-1.5..1.5f64),
        finger in 0.0..0.04f64,
        qd in proptest::array::uniform8(-2.0..2.0f64),
        qdd in proptest::array::uniform8(-5.0..5.0f64),
    ) {
        let kin = load("tests/fixtures/panda.urdf");
        let chain = kin.chain(None, Some("panda_leftfinger")).unwrap();
        let mut q = arm.to_vec();
        q.push(finger);
        check_identities("panda fingers", &chain, &q, &qd, &qdd);
    }
}

#[test]
#[should_panic(expected = "aba: the chain has a mimic joint")]
fn aba_refuses_a_chain_with_a_mimic_joint() {
    let kin = load("tests/fixtures/panda.urdf");
    let chain = kin.chain(None, Some("panda_leftfinger")).unwrap();
    let d = Dynamics::new(&chain, gravity_z(), None);
    assert!(!aba::applies(&d));
    let mut data = Data::new(&chain);
    let mut qdd = [0.0; 8];
    let _ = aba(&d, &mut data, &[0.1; 8], &[0.0; 8], &[0.0; 8], &mut qdd);
}
