//! The dynamics algorithms allocate nothing per call once their `Data` exists: a counting
//! global allocator (the `allocation-counter` crate, linked into this test alone) sees no
//! allocation during RNEA, gravity, nonlinear effects, CRBA,
//! forward dynamics and the energies, on the cobot and on Panda's finger chain (with its
//! mimic branch), payload included.

use nalgebra::{Matrix3, Vector3};
use urdfkin::dynamics::{self, Data, Dynamics, JointState, Payload};
use urdfkin::kinematics::RobotKinematics;
use urdfkin::model::{urdf, ScanLimits};

#[test]
fn no_algorithm_allocates_per_call() {
    let panda = std::fs::read_to_string(format!("{}/tests/fixtures/panda.urdf", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let cases = [
        (urdfkin::store::COBOT_URDF.to_string(), "link_6"),
        (panda, "panda_leftfinger"),
    ];
    for (text, tip) in cases {
        let kin = RobotKinematics::new(urdf::parse(text.as_bytes(), &ScanLimits::default()).unwrap());
        let chain = kin.chain(None, Some(tip)).unwrap();
        let n = chain.dof();
        let payload = Payload {
            mass: 1.0,
            com: Vector3::new(0.0, 0.0, 0.1),
            inertia: Matrix3::identity() * 1e-3,
        };
        let d = Dynamics::new(&chain, Vector3::new(0.0, 0.0, -9.81), Some(&payload));
        let mut data = Data::new(&chain);
        let q: Vec<f64> = (0..n).map(|i| 0.01 + 0.1 * i as f64).collect();
        let (qd, qdd) = (vec![0.3; n], vec![-0.2; n]);
        let (mut out, mut tau) = (vec![0.0; n], vec![0.0; n]);
        let counted = allocation_counter::measure(|| {
            for _ in 0..100 {
                let state = JointState {
                    q: &q,
                    qd: Some(&qd),
                    qdd: Some(&qdd),
                };
                dynamics::rnea(&d, &mut data, state, &mut tau);
                dynamics::gravity_torques(&d, &mut data, &q, &mut out);
                dynamics::nonlinear_effects(&d, &mut data, &q, &qd, &mut out);
                dynamics::crba(&d, &mut data, &q);
                dynamics::forward_dynamics(&d, &mut data, &q, &qd, &tau, &mut out).unwrap();
                std::hint::black_box(dynamics::kinetic_energy(&d, &mut data, &q, &qd));
                std::hint::black_box(dynamics::potential_energy(&d, &mut data, &q));
            }
        });
        assert_eq!(
            counted.count_total, 0,
            "{tip}: {} allocations in 100 rounds",
            counted.count_total
        );
        // And the answer is the one asked for: fd(rnea) = qdd.
        assert!(out.iter().zip(&qdd).all(|(a, b)| (a - b).abs() < 1e-9), "{out:?}");
    }
}
