//! An independent forward kinematics for checking the service: a plain product of 4×4
//! matrices over the origins urdf-rs reads, sharing no code with the crate.

pub type M4 = [[f64; 4]; 4];

fn mul(a: &M4, b: &M4) -> M4 {
    let mut m = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            m[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

fn identity() -> M4 {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

fn translation(v: [f64; 3]) -> M4 {
    let mut m = identity();
    m[0][3] = v[0];
    m[1][3] = v[1];
    m[2][3] = v[2];
    m
}

fn rot(r: [[f64; 3]; 3]) -> M4 {
    let mut m = identity();
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = r[i][j];
        }
    }
    m
}

/// Rotation by `angle` about unit `axis` (Rodrigues).
fn axis_angle(a: [f64; 3], angle: f64) -> M4 {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let (x, y, z) = (a[0] / n, a[1] / n, a[2] / n);
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    rot([
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ])
}

fn origin(xyz: [f64; 3], rpy: [f64; 3]) -> M4 {
    let rz = axis_angle([0.0, 0.0, 1.0], rpy[2]);
    let ry = axis_angle([0.0, 1.0, 0.0], rpy[1]);
    let rx = axis_angle([1.0, 0.0, 0.0], rpy[0]);
    mul(&translation(xyz), &mul(&rz, &mul(&ry, &rx)))
}

/// A URDF read with urdf-rs, for walking parent links by name.
pub struct Reference {
    robot: urdf_rs::Robot,
}

impl Reference {
    pub fn new(text: &str) -> Self {
        Reference {
            robot: urdf_rs::read_from_string(text).unwrap(),
        }
    }

    /// Joints from `base` (an ancestor) down to `tip`, base first.
    fn path(&self, base: &str, tip: &str) -> Vec<&urdf_rs::Joint> {
        let mut path = Vec::new();
        let mut link = tip.to_string();
        while link != base {
            let joint = self
                .robot
                .joints
                .iter()
                .find(|j| j.child.link == link)
                .expect("base is not an ancestor of tip");
            path.push(joint);
            link = joint.parent.link.clone();
        }
        path.reverse();
        path
    }

    /// Names of the moving, non-mimic joints from base to tip.
    pub fn moving_joints(&self, base: &str, tip: &str) -> Vec<String> {
        self.path(base, tip)
            .into_iter()
            .filter(|j| j.mimic.is_none() && !matches!(j.joint_type, urdf_rs::JointType::Fixed))
            .map(|j| j.name.clone())
            .collect()
    }

    /// T_base_tip(q) for a chain without mimic joints.
    pub fn fk(&self, base: &str, tip: &str, q: &[f64]) -> M4 {
        let mut t = identity();
        let mut next = q.iter();
        for joint in self.path(base, tip) {
            t = mul(&t, &origin(joint.origin.xyz.0, joint.origin.rpy.0));
            match joint.joint_type {
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    t = mul(&t, &axis_angle(joint.axis.xyz.0, *next.next().unwrap()));
                }
                urdf_rs::JointType::Prismatic => {
                    let a = joint.axis.xyz.0;
                    let v = *next.next().unwrap();
                    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                    t = mul(&t, &translation([a[0] / n * v, a[1] / n * v, a[2] / n * v]));
                }
                _ => {}
            }
        }
        assert!(next.next().is_none(), "too many joint values");
        t
    }
}
