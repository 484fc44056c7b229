//! SO(3) helpers for the smoother: hat map, Exp/Log (through nalgebra's scaled axis), and the
//! inverse left/right Jacobians that linearise Log under a small perturbation:
//!   Log(Exp(δ)·R) ≈ φ + J_l⁻¹(φ)·δ,   Log(R·Exp(δ)) ≈ φ + J_r⁻¹(φ)·δ,   φ = Log(R).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// [v]×: the matrix of v × ·.
pub fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

pub fn exp(v: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(*v)
}

pub fn log(r: &UnitQuaternion<f64>) -> Vector3<f64> {
    r.scaled_axis()
}

/// J_l⁻¹(φ) = I − ½[φ]× + (1/θ² − (1 + cos θ)/(2θ sin θ))·[φ]×², θ = |φ| (series below 1e-4).
pub fn left_jacobian_inv(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t = phi.norm();
    let h = hat(phi);
    let c = if t < 1e-4 { 1.0 / 12.0 + t * t / 720.0 } else { 1.0 / (t * t) - (1.0 + t.cos()) / (2.0 * t * t.sin()) };
    Matrix3::identity() - 0.5 * h + c * h * h
}

/// J_r⁻¹(φ) = J_l⁻¹(−φ).
pub fn right_jacobian_inv(phi: &Vector3<f64>) -> Matrix3<f64> {
    left_jacobian_inv(&-phi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn vec3() -> impl Strategy<Value = Vector3<f64>> {
        (-2.0..2.0f64, -2.0..2.0f64, -2.0..2.0f64).prop_map(|(x, y, z)| Vector3::new(x, y, z))
    }

    proptest! {
        #[test]
        fn log_inverts_exp(v in vec3()) {
            prop_assume!(v.norm() < 3.0);
            prop_assert!((log(&exp(&v)) - v).norm() < 1e-9);
        }

        #[test]
        fn inverse_jacobians_match_finite_differences(phi in vec3(), d in vec3()) {
            prop_assume!(phi.norm() < 2.8 && phi.norm() > 1e-3);
            let r = exp(&phi);
            let h = 1e-6;
            let d = d.normalize();
            let left = (log(&(exp(&(d * h)) * r)) - log(&(exp(&(-d * h)) * r))) / (2.0 * h);
            let right = (log(&(r * exp(&(d * h)))) - log(&(r * exp(&(-d * h))))) / (2.0 * h);
            prop_assert!((left - left_jacobian_inv(&phi) * d).norm() < 1e-6, "{} vs {}", left, left_jacobian_inv(&phi) * d);
            prop_assert!((right - right_jacobian_inv(&phi) * d).norm() < 1e-6);
        }
    }
}
