//! Forward kinematics of the fixtures written from published dimensions, checked against
//! models evaluated here without the crate's chains: the PUMA 560 against its
//! Denavit–Hartenberg table, the KUKA KR 6 R900 sixx against the OPW forward kinematics, and
//! the reframed IRB 120 against the original file up to its base and tool transforms. Each
//! is also checked to be six revolute joints ending in a spherical wrist.

mod dh_fixtures {
    use std::f64::consts::{FRAC_PI_2, PI};

    use nalgebra::{IsometryMatrix3, Matrix3, Matrix4, Vector3};

    use crate::kinematics::chain::Motion;
    use crate::kinematics::testing::load;
    use crate::kinematics::RobotKinematics;
    use crate::model::JointKind;

    /// Random configurations per fixture.
    const SAMPLES: usize = 50;
    /// Largest entry-wise difference accepted between two 4×4 poses.
    const TOLERANCE: f64 = 1e-12;

    use crate::kinematics::testing::XorShift;

    impl XorShift {
        /// Six joint values uniform in [-π, π).
        fn q(&mut self) -> [f64; 6] {
            std::array::from_fn(|_| PI * (2.0 * self.unit() - 1.0))
        }
    }

    #[rustfmt::skip]
    fn rot_x(angle: f64) -> Matrix4<f64> {
        let (s, c) = angle.sin_cos();
        Matrix4::new(
            1.0, 0.0, 0.0, 0.0,
            0.0, c, -s, 0.0,
            0.0, s, c, 0.0,
            0.0, 0.0, 0.0, 1.0,
        )
    }

    #[rustfmt::skip]
    fn rot_y(angle: f64) -> Matrix4<f64> {
        let (s, c) = angle.sin_cos();
        Matrix4::new(
            c, 0.0, s, 0.0,
            0.0, 1.0, 0.0, 0.0,
            -s, 0.0, c, 0.0,
            0.0, 0.0, 0.0, 1.0,
        )
    }

    #[rustfmt::skip]
    fn rot_z(angle: f64) -> Matrix4<f64> {
        let (s, c) = angle.sin_cos();
        Matrix4::new(
            c, -s, 0.0, 0.0,
            s, c, 0.0, 0.0,
            0.0, 0.0, 1.0, 0.0,
            0.0, 0.0, 0.0, 1.0,
        )
    }

    #[rustfmt::skip]
    fn trans(x: f64, y: f64, z: f64) -> Matrix4<f64> {
        Matrix4::new(
            1.0, 0.0, 0.0, x,
            0.0, 1.0, 0.0, y,
            0.0, 0.0, 1.0, z,
            0.0, 0.0, 0.0, 1.0,
        )
    }

    /// The pose of a URDF `<origin xyz rpy>`: `Trans(xyz)·Rz(yaw)·Ry(pitch)·Rx(roll)`.
    fn origin(xyz: [f64; 3], rpy: [f64; 3]) -> Matrix4<f64> {
        trans(xyz[0], xyz[1], xyz[2]) * rot_z(rpy[2]) * rot_y(rpy[1]) * rot_x(rpy[0])
    }

    fn assert_pose_near(got: &IsometryMatrix3<f64>, want: &Matrix4<f64>, what: &str) {
        let got = got.to_homogeneous();
        let err = (got - want).abs().max();
        assert!(err <= TOLERANCE, "{what}: error {err:e}\ngot {got}\nwant {want}");
    }

    fn load_clean(path: &str) -> RobotKinematics {
        let kin = load(path);
        assert!(kin.robot().warnings.is_empty(), "{path}: {:?}", kin.robot().warnings);
        kin
    }

    /// The chain `base → tool0` has six revolute joints, and at q = 0 the axes of joints
    /// 4, 5 and 6 (from the chain's zero-configuration joint frames, axis = local z) meet in
    /// one point, with neither 4 and 5 nor 5 and 6 parallel: a spherical wrist.
    fn assert_six_revolute_with_spherical_wrist(kin: &RobotKinematics, base: &str) {
        let chain = kin.chain(Some(base), Some("tool0")).unwrap();
        assert_eq!(chain.dof(), 6);
        assert_eq!(chain.steps.len(), 6);
        for step in &chain.steps {
            let joint = &kin.robot().joints[step.joint];
            assert_eq!(joint.kind, JointKind::Revolute, "{}", joint.name);
            assert_eq!(step.motion, Motion::Rotation, "{}", joint.name);
        }
        let mut frame = IsometryMatrix3::identity();
        let axes: Vec<(Vector3<f64>, Vector3<f64>)> = chain
            .steps
            .iter()
            .map(|step| {
                frame *= *step.pre; // · Rz(0) = identity
                (frame.translation.vector, frame.rotation.matrix().column(2).into_owned())
            })
            .collect();
        let [(p4, h4), (p5, h5), (p6, h6)] = [axes[3], axes[4], axes[5]];
        let n = h4.cross(&h5);
        assert!(n.norm() > 1e-6, "axes 4 and 5 are parallel");
        assert!(h5.cross(&h6).norm() > 1e-6, "axes 5 and 6 are parallel");
        let gap = (p5 - p4).dot(&n).abs() / n.norm();
        assert!(gap < TOLERANCE, "axes 4 and 5 miss each other by {gap:e} m");
        // The point of axis 4 nearest to axis 5 (here: on both), then its distance to axis 6.
        let centre = p4 + h4 * (p5 - p4).cross(&h5).dot(&n) / n.norm_squared();
        let off_axis_5 = (centre - p5).cross(&h5).norm();
        let off_axis_6 = (centre - p6).cross(&h6).norm();
        assert!(
            off_axis_5 < TOLERANCE && off_axis_6 < TOLERANCE,
            "wrist centre {centre:?}: {off_axis_5:e} m from axis 5, {off_axis_6:e} m from axis 6"
        );
    }

    fn assert_limits_deg(kin: &RobotKinematics, base: &str, limits_deg: &[(f64, f64); 6]) {
        let chain = kin.chain(Some(base), Some("tool0")).unwrap();
        for (got, &(lower, upper)) in chain.limits.iter().zip(limits_deg) {
            let (l, u) = got.unwrap();
            assert!((l - lower.to_radians()).abs() < 1e-15 && (u - upper.to_radians()).abs() < 1e-15);
        }
    }

    // ----- PUMA 560: standard DH -----

    /// `(d, a, α)` per row (θ offsets are zero), Corke's standard-DH PUMA 560 with the
    /// 26.45 in pedestal as d1.
    const PUMA_DH: [(f64, f64, f64); 6] = [
        (0.67183, 0.0, FRAC_PI_2),
        (0.0, 0.4318, 0.0),
        (0.15005, 0.0203, -FRAC_PI_2),
        (0.4318, 0.0, FRAC_PI_2),
        (0.0, 0.0, -FRAC_PI_2),
        (0.0, 0.0, 0.0),
    ];
    /// tool0 is DH frame 6 moved this far along its z axis (m).
    const PUMA_TOOL_Z: f64 = 0.05;
    /// Corke's qlim (deg).
    const PUMA_QLIM_DEG: [(f64, f64); 6] = [
        (-160.0, 160.0),
        (-45.0, 225.0),
        (-225.0, 45.0),
        (-110.0, 170.0),
        (-100.0, 100.0),
        (-266.0, 266.0),
    ];

    /// `Π Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)`, then the tool offset.
    fn puma_dh_fk(q: &[f64; 6]) -> Matrix4<f64> {
        let arm = (0..6).fold(Matrix4::<f64>::identity(), |t, i| {
            let (d, a, alpha) = PUMA_DH[i];
            t * rot_z(q[i]) * trans(0.0, 0.0, d) * trans(a, 0.0, 0.0) * rot_x(alpha)
        });
        arm * trans(0.0, 0.0, PUMA_TOOL_Z)
    }

    #[test]
    fn puma560_matches_its_dh_table() {
        let kin = load_clean("tests/fixtures/puma560.urdf");
        assert_eq!(kin.robot().links[kin.default_tip()].name, "tool0");
        let chain = kin.chain(Some("base_link"), Some("tool0")).unwrap();
        let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
        for q in std::iter::once([0.0; 6]).chain((0..SAMPLES).map(|_| rng.q())) {
            assert_pose_near(&chain.tip_pose(&q), &puma_dh_fk(&q), &format!("q = {q:?}"));
        }
        // The "L-shaped" zero pose: the forearm up, the shoulder offset d3 along −y; without
        // the pedestal and the tool this is the toolbox's (0.4521, −0.15005, 0.4318).
        let zero = chain.tip_pose(&[0.0; 6]).translation.vector;
        let want = Vector3::new(0.4318 + 0.0203, -0.15005, 0.67183 + 0.4318 + PUMA_TOOL_Z);
        assert!((zero - want).abs().max() < TOLERANCE, "{zero:?}");
    }

    #[test]
    fn puma560_has_a_spherical_wrist_and_the_published_limits() {
        let kin = load_clean("tests/fixtures/puma560.urdf");
        assert_six_revolute_with_spherical_wrist(&kin, "base_link");
        assert_limits_deg(&kin, "base_link", &PUMA_QLIM_DEG);
    }

    // ----- KUKA KR 6 R900 sixx: OPW -----

    /// The OPW parameters of Brandstötter, Angerer and Hofbaur (2014) with the joint
    /// offsets and sign corrections of ROS-Industrial opw_kinematics.
    struct Opw {
        a1: f64,
        a2: f64,
        b: f64,
        c1: f64,
        c2: f64,
        c3: f64,
        c4: f64,
        offsets: [f64; 6],
        signs: [f64; 6],
    }

    const KR6R900SIXX: Opw = Opw {
        a1: 0.025,
        a2: -0.035,
        b: 0.0,
        c1: 0.400,
        c2: 0.455,
        c3: 0.420,
        c4: 0.080,
        offsets: [0.0, -FRAC_PI_2, 0.0, 0.0, 0.0, 0.0],
        signs: [-1.0, 1.0, 1.0, -1.0, 1.0, -1.0],
    };

    /// From the kuka_kr6_support xacro (deg).
    const KR6R900SIXX_LIMITS_DEG: [(f64, f64); 6] = [
        (-170.0, 170.0),
        (-190.0, 45.0),
        (-120.0, 156.0),
        (-185.0, 185.0),
        (-120.0, 120.0),
        (-350.0, 350.0),
    ];

    /// The OPW forward kinematics: the wrist centre `c` from the arm angles, the
    /// orientation `R_0e = R_0c·R_ce` (`R_0c` from θ1 and θ2 + θ3, `R_ce` the wrist's ZYZ
    /// angles θ4, θ5, θ6), and the end point `c + c4·R_0e·ẑ`. The robot's joint values
    /// become the paper's angles as `θ_i = sign_i·q_i − offset_i`.
    #[rustfmt::skip]
    fn opw_fk(p: &Opw, joints: &[f64; 6]) -> Matrix4<f64> {
        let q: [f64; 6] = std::array::from_fn(|i| joints[i] * p.signs[i] - p.offsets[i]);
        let psi3 = p.a2.atan2(p.c3);
        let k = p.a2.hypot(p.c3);
        let cx1 = p.c2 * q[1].sin() + k * (q[1] + q[2] + psi3).sin() + p.a1;
        let cy1 = p.b;
        let cz1 = p.c2 * q[1].cos() + k * (q[1] + q[2] + psi3).cos();
        let (s1, c1) = q[0].sin_cos();
        let centre = Vector3::new(cx1 * c1 - cy1 * s1, cx1 * s1 + cy1 * c1, cz1 + p.c1);
        let (s23, c23) = (q[1] + q[2]).sin_cos();
        let (s4, c4) = q[3].sin_cos();
        let (s5, c5) = q[4].sin_cos();
        let (s6, c6) = q[5].sin_cos();
        let r_0c = Matrix3::new(
            c1 * c23, -s1, c1 * s23,
            s1 * c23, c1, s1 * s23,
            -s23, 0.0, c23,
        );
        let r_ce = Matrix3::new(
            c4 * c5 * c6 - s4 * s6, -c4 * c5 * s6 - s4 * c6, c4 * s5,
            s4 * c5 * c6 + c4 * s6, -s4 * c5 * s6 + c4 * c6, s4 * s5,
            -s5 * c6, s5 * s6, c5,
        );
        let r_0e = r_0c * r_ce;
        let end = centre + p.c4 * r_0e.column(2);
        let mut t = Matrix4::identity();
        t.fixed_view_mut::<3, 3>(0, 0).copy_from(&r_0e);
        t.fixed_view_mut::<3, 1>(0, 3).copy_from(&end);
        t
    }

    #[test]
    fn kr6r900sixx_matches_the_opw_forward_kinematics() {
        let kin = load_clean("tests/fixtures/kuka_kr6r900sixx.urdf");
        assert_eq!(kin.robot().links[kin.default_tip()].name, "tool0");
        // The OPW frames are base_link and tool0 themselves: no fixed transform to apply.
        let chain = kin.chain(Some("base_link"), Some("tool0")).unwrap();
        let mut rng = XorShift(0x2545_F491_4F6C_DD1D);
        for q in std::iter::once([0.0; 6]).chain((0..SAMPLES).map(|_| rng.q())) {
            assert_pose_near(&chain.tip_pose(&q), &opw_fk(&KR6R900SIXX, &q), &format!("q = {q:?}"));
        }
        // The paper's zero pose (arm straight up) is q2 = −π/2 in the robot's joint values.
        let up = chain.tip_pose(&[0.0, -FRAC_PI_2, 0.0, 0.0, 0.0, 0.0]);
        let p = &KR6R900SIXX;
        let want = origin([p.a1 + p.a2, 0.0, p.c1 + p.c2 + p.c3 + p.c4], [0.0; 3]);
        assert_pose_near(&up, &want, "OPW zero pose");
    }

    #[test]
    fn kr6r900sixx_has_a_spherical_wrist_and_the_published_limits() {
        let kin = load_clean("tests/fixtures/kuka_kr6r900sixx.urdf");
        assert_six_revolute_with_spherical_wrist(&kin, "base_link");
        assert_limits_deg(&kin, "base_link", &KR6R900SIXX_LIMITS_DEG);
    }

    // ----- IRB 120 reframed: the same robot in other frames -----

    /// `world → base_link` of irb120_reframed.urdf.
    fn irb120_base() -> Matrix4<f64> {
        origin([0.1, -0.2, 0.5], [0.3, -0.2, 1.1])
    }

    /// `flange (= the original link_6) → tool0` of irb120_reframed.urdf.
    fn irb120_tool() -> Matrix4<f64> {
        origin([0.12, 0.015, -0.02], [0.35, 1.25, -0.6])
    }

    #[test]
    fn irb120_reframed_is_the_original_between_its_base_and_tool_transforms() {
        let original = load_clean("tests/fixtures/irb120.urdf");
        let reframed = load_clean("tests/fixtures/irb120_reframed.urdf");
        let arm = original.chain(Some("base_link"), Some("link_6")).unwrap();
        let chain = reframed.chain(Some("world"), Some("tool0")).unwrap();
        let names = |kin: &RobotKinematics, joints: &[usize]| -> Vec<String> {
            joints.iter().map(|&j| kin.robot().joints[j].name.clone()).collect()
        };
        assert_eq!(names(&reframed, &chain.joints), names(&original, &arm.joints));
        assert_eq!(chain.limits, arm.limits);
        // Every joint axis is oblique in its own frame (two or more non-zero components).
        for &j in &chain.joints {
            let joint = &reframed.robot().joints[j];
            let nonzero = joint.axis.iter().filter(|c| c.abs() > 1e-3).count();
            assert!(nonzero >= 2, "{}: axis {:?}", joint.name, joint.axis);
        }
        let (base, tool) = (irb120_base(), irb120_tool());
        let mut rng = XorShift(0xD1B5_4A32_D192_ED03);
        for q in std::iter::once([0.0; 6]).chain((0..SAMPLES).map(|_| rng.q())) {
            let want = base * arm.tip_pose(&q).to_homogeneous() * tool;
            assert_pose_near(&chain.tip_pose(&q), &want, &format!("q = {q:?}"));
        }
    }

    #[test]
    fn irb120_reframed_has_a_spherical_wrist() {
        let kin = load_clean("tests/fixtures/irb120_reframed.urdf");
        assert_eq!(kin.robot().links[kin.robot().root].name, "world");
        assert_six_revolute_with_spherical_wrist(&kin, "world");
    }
}
