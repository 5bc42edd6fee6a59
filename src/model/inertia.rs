//! The mass properties of a rigid body as dynamics algorithms use them.
//!
//! A [`RigidBodyInertia`] holds the ten inertial parameters of a body in some frame `F`:
//! its mass `m`, its first moment `h = m·c` (`c` the centre of mass in `F`) and its
//! rotational inertia `Ī` about `F`'s origin (not about the centre of mass). In this form
//! bodies add by adding their parameters, and a change of frame is a closed formula, which
//! is what the composite-rigid-body and Newton–Euler algorithms need (Featherstone, *Rigid
//! Body Dynamics Algorithms*, §2.13).

use nalgebra::{IsometryMatrix3, Matrix3, Vector3};

use super::Inertial;

/// The skew-symmetric matrix `[v]` with `[v]·w = v × w`.
#[inline]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Mass, first moment and rotational inertia about the frame origin of a rigid body (or of
/// several bodies rigidly joined), in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBodyInertia {
    /// Mass (kg), >= 0.
    pub mass: f64,
    /// `m·c`, with `c` the centre of mass in this frame (kg·m).
    pub first_moment: Vector3<f64>,
    /// Rotational inertia about this frame's origin, in this frame's axes (kg·m²).
    pub rotational: Matrix3<f64>,
}

impl Default for RigidBodyInertia {
    fn default() -> Self {
        RigidBodyInertia::zero()
    }
}

impl RigidBodyInertia {
    /// No mass at all.
    pub fn zero() -> Self {
        RigidBodyInertia {
            mass: 0.0,
            first_moment: Vector3::zeros(),
            rotational: Matrix3::zeros(),
        }
    }

    /// A body of `mass` with its centre of mass at `com` and rotational inertia `about_com`
    /// about the centre of mass (this frame's axes).
    pub fn from_com(mass: f64, com: Vector3<f64>, about_com: Matrix3<f64>) -> Self {
        let c = skew(&com);
        RigidBodyInertia {
            mass,
            first_moment: com * mass,
            // Parallel axis: Ī = I_c − m·[c]².
            rotational: about_com - c * c * mass,
        }
    }

    /// A URDF `<inertial>` in its link's frame.
    pub fn from_inertial(inertial: &Inertial) -> Self {
        let frame = &inertial.origin.transform;
        let r = frame.rotation.matrix();
        RigidBodyInertia::from_com(
            inertial.mass,
            frame.translation.vector,
            r * inertial.inertia * r.transpose(),
        )
    }

    /// The same body expressed in frame `P`, where `p_from_self` is the pose of this frame
    /// in `P` (`T_P_F`).
    pub fn transformed(&self, p_from_self: &IsometryMatrix3<f64>) -> Self {
        let r = p_from_self.rotation.matrix();
        let t = &p_from_self.translation.vector;
        let h = r * self.first_moment;
        let (sh, st) = (skew(&h), skew(t));
        RigidBodyInertia {
            mass: self.mass,
            first_moment: h + t * self.mass,
            // Ī_P = R·Ī·Rᵀ − ([h'][t] + [t][h']) − m·[t]², h' = R·h.
            rotational: r * self.rotational * r.transpose() - (sh * st + st * sh) - st * st * self.mass,
        }
    }

    /// The centre of mass in this frame, if there is mass.
    pub fn com(&self) -> Option<Vector3<f64>> {
        (self.mass > 0.0).then(|| self.first_moment / self.mass)
    }

    /// The rotational inertia about the centre of mass (zero without mass).
    pub fn about_com(&self) -> Matrix3<f64> {
        match self.com() {
            Some(c) => {
                let s = skew(&c);
                self.rotational + s * s * self.mass
            }
            None => self.rotational,
        }
    }

    /// Whether the body has neither mass nor rotational inertia.
    pub fn is_zero(&self) -> bool {
        self.mass == 0.0 && self.rotational.iter().all(|&v| v == 0.0)
    }
}

impl std::ops::AddAssign for RigidBodyInertia {
    fn add_assign(&mut self, other: Self) {
        self.mass += other.mass;
        self.first_moment += other.first_moment;
        self.rotational += other.rotational;
    }
}

impl std::ops::Add for RigidBodyInertia {
    type Output = Self;
    fn add(mut self, other: Self) -> Self {
        self += other;
        self
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix6, Rotation3, Translation3};

    use super::*;

    /// Featherstone's 6×6 spatial inertia (angular rows first) of the body.
    fn spatial(i: &RigidBodyInertia) -> Matrix6<f64> {
        let h = skew(&i.first_moment);
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&i.rotational);
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&h);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&h.transpose());
        m.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * i.mass));
        m
    }

    /// The motion transform `X` from `P` to `F` for `T_P_F`.
    fn motion_transform(t: &IsometryMatrix3<f64>) -> Matrix6<f64> {
        let e = t.rotation.matrix().transpose();
        let r = skew(&t.translation.vector);
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&e);
        x.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-e * r));
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&e);
        x
    }

    fn body() -> RigidBodyInertia {
        let about_com = Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.25, 0.03, -0.02, 0.03, 0.2);
        RigidBodyInertia::from_com(2.5, Vector3::new(0.1, -0.2, 0.3), about_com)
    }

    #[test]
    fn a_change_of_frame_is_the_congruence_of_the_spatial_inertia() {
        let i = body();
        let t = IsometryMatrix3::from_parts(
            Translation3::new(0.4, 0.5, -0.6),
            Rotation3::from_euler_angles(0.3, -1.1, 2.0),
        );
        let x = motion_transform(&t);
        // Kinetic energy is frame independent: I_P = Xᵀ·I_F·X.
        let want = x.transpose() * spatial(&i) * x;
        let got = spatial(&i.transformed(&t));
        assert!((got - want).abs().max() < 1e-14, "{got}\n{want}");
    }

    #[test]
    fn centre_of_mass_and_inertia_about_it_round_trip() {
        let i = body();
        assert!((i.com().unwrap() - Vector3::new(0.1, -0.2, 0.3)).norm() < 1e-15);
        let back = i.about_com();
        assert!(
            (back - Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.25, 0.03, -0.02, 0.03, 0.2))
                .abs()
                .max()
                < 1e-15
        );
        // A point mass's kinetic energy about the origin: ½ m |ω × c|².
        let point = RigidBodyInertia::from_com(3.0, Vector3::new(1.0, 2.0, 0.5), Matrix3::zeros());
        let w = Vector3::new(0.2, -0.7, 1.3);
        let v = w.cross(&Vector3::new(1.0, 2.0, 0.5));
        let energy = 0.5 * (w.transpose() * point.rotational * w)[0];
        assert!((energy - 0.5 * 3.0 * v.norm_squared()).abs() < 1e-13);
    }
}
