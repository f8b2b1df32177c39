//! Small rotation helpers on MuJoCo's conventions: quaternions are (w, x, y, z), matrices
//! row-major. Kept here so observation, reward and termination code agree on frames.

/// Rotation matrix (row-major) of a unit quaternion (w, x, y, z).
pub fn quat_to_mat(q: &[f64; 4]) -> [[f64; 3]; 3] {
    let [w, x, y, z] = *q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// Expresses a world-frame vector in the body frame: Rᵀ v.
pub fn rotate_inverse(r: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [
        r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
        r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
        r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2],
    ]
}

/// Roll and pitch (rad) of a unit quaternion, ZYX Euler convention.
pub fn roll_pitch(q: &[f64; 4]) -> (f64, f64) {
    let [w, x, y, z] = *q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    (roll, pitch)
}

/// Yaw (rad) of a unit quaternion, ZYX Euler convention.
pub fn yaw(q: &[f64; 4]) -> f64 {
    let [w, x, y, z] = *q;
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// An angle wrapped to [−π, π).
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    (a + PI).rem_euclid(TAU) - PI
}

/// Hamilton product a ⊗ b.
pub fn quat_mul(a: &[f64; 4], b: &[f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// Quaternion of a rotation by `angle` about the world z axis.
pub fn quat_from_yaw(angle: f64) -> [f64; 4] {
    [(angle * 0.5).cos(), 0.0, 0.0, (angle * 0.5).sin()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_quaternion_rotates_x_into_y() {
        let r = quat_to_mat(&quat_from_yaw(std::f64::consts::FRAC_PI_2));
        // World x axis seen from a body yawed +90°: points along body −y.
        let v = rotate_inverse(&r, &[1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-12 && (v[1] + 1.0).abs() < 1e-12);
        assert!((yaw(&quat_from_yaw(0.7)) - 0.7).abs() < 1e-12);
    }

    #[test]
    fn roll_pitch_of_pure_rotations() {
        let a = 0.3f64;
        let qx = [(a / 2.0).cos(), (a / 2.0).sin(), 0.0, 0.0];
        let qy = [(a / 2.0).cos(), 0.0, (a / 2.0).sin(), 0.0];
        let (r, p) = roll_pitch(&qx);
        assert!((r - a).abs() < 1e-12 && p.abs() < 1e-12);
        let (r, p) = roll_pitch(&qy);
        assert!(r.abs() < 1e-12 && (p - a).abs() < 1e-12);
        let q = quat_mul(&quat_from_yaw(1.0), &qy);
        assert!((roll_pitch(&q).1 - a).abs() < 1e-12 && (yaw(&q) - 1.0).abs() < 1e-12);
    }
}
