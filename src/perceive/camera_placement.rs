//! Places a person's metric 3D landmarks (a body-centred frame with the camera's axes: OpenCV,
//! x right, y down, z forward, metres) in the camera frame: the translation t whose pinhole
//! projection of X_i + t best matches the 2D landmarks p_i (px).
//!
//! Linear start: u_i·(Z_i + t_z) = f·(X_i + t_x) + c_x·(Z_i + t_z) (and the same for v) is linear
//! in t; weighted least squares over the landmarks gives t₀. Gauss–Newton then minimises the true
//! reprojection error Σ w_i·|π(X_i + t) − p_i|², π(P) = (f·P_x/P_z + c_x, f·P_y/P_z + c_y), from t₀.

use nalgebra::{Matrix3, Vector2, Vector3};

/// Pinhole intrinsics (px): square pixels, no skew.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Intrinsics {
    pub focal_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
}

impl Intrinsics {
    /// The default for an uncalibrated W × H video: f = √(W² + H²), the principal point at the
    /// centre.
    pub fn from_frame_size(width_px: usize, height_px: usize) -> Self {
        let (w, h) = (width_px as f64, height_px as f64);
        Self { focal_px: (w * w + h * h).sqrt(), cx_px: w / 2.0, cy_px: h / 2.0 }
    }

    pub fn project(&self, p: &Vector3<f64>) -> Vector2<f64> {
        Vector2::new(self.focal_px * p.x / p.z + self.cx_px, self.focal_px * p.y / p.z + self.cy_px)
    }
}

/// The fitted placement and its RMS reprojection residual (px).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    pub translation_m: Vector3<f64>,
    pub rms_px: f64,
}

/// Fits t; `None` when fewer than 3 landmarks carry weight or the fit puts the person behind
/// the camera.
pub fn place_in_camera(points: &[Vector3<f64>], pixels: &[Vector2<f64>], weights: &[f64], k: &Intrinsics) -> Option<Placement> {
    let used: Vec<usize> = (0..points.len().min(pixels.len()).min(weights.len())).filter(|&i| weights[i] > 0.0 && weights[i].is_finite()).collect();
    if used.len() < 3 {
        return None;
    }
    // ---- linear start: rows a·t = b per coordinate
    let (mut ata, mut atb) = (Matrix3::<f64>::zeros(), Vector3::<f64>::zeros());
    for &i in &used {
        let (x, p, w) = (points[i], pixels[i], weights[i]);
        for (a, b) in [
            (Vector3::new(k.focal_px, 0.0, k.cx_px - p.x), (p.x - k.cx_px) * x.z - k.focal_px * x.x),
            (Vector3::new(0.0, k.focal_px, k.cy_px - p.y), (p.y - k.cy_px) * x.z - k.focal_px * x.y),
        ] {
            ata += w * a * a.transpose();
            atb += w * a * b;
        }
    }
    let mut t = ata.cholesky()?.solve(&atb);
    // ---- Gauss–Newton on the reprojection error
    let residual = |t: &Vector3<f64>| -> f64 { used.iter().map(|&i| weights[i] * (k.project(&(points[i] + t)) - pixels[i]).norm_squared()).sum() };
    for _ in 0..10 {
        let (mut jtj, mut jtr) = (Matrix3::<f64>::zeros(), Vector3::<f64>::zeros());
        for &i in &used {
            let c = points[i] + t;
            if c.z <= 1e-6 {
                return None;
            }
            let r = k.project(&c) - pixels[i];
            // ∂π/∂t = f/Z · [[1, 0, −X/Z], [0, 1, −Y/Z]]
            let ju = Vector3::new(k.focal_px / c.z, 0.0, -k.focal_px * c.x / (c.z * c.z));
            let jv = Vector3::new(0.0, k.focal_px / c.z, -k.focal_px * c.y / (c.z * c.z));
            let w = weights[i];
            jtj += w * (ju * ju.transpose() + jv * jv.transpose());
            jtr += w * (ju * r.x + jv * r.y);
        }
        let Some(step) = jtj.cholesky().map(|c| c.solve(&(-jtr))) else { break };
        let before = residual(&t);
        let next = t + step;
        if residual(&next) >= before {
            break;
        }
        t = next;
        if step.norm() < 1e-9 {
            break;
        }
    }
    if used.iter().any(|&i| (points[i] + t).z <= 1e-6) {
        return None;
    }
    let w_sum: f64 = used.iter().map(|&i| weights[i]).sum();
    Some(Placement { translation_m: t, rms_px: (residual(&t) / w_sum).sqrt() })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 33-point body-sized cloud (metres, camera axes, centred near the hips).
    fn body() -> Vec<Vector3<f64>> {
        (0..33).map(|i| {
            let a = i as f64 * 0.7;
            Vector3::new(0.25 * a.sin(), -0.9 + 1.7 * (i as f64 / 32.0), 0.15 * (1.3 * a).cos())
        }).collect()
    }

    #[test]
    fn the_fit_recovers_a_known_placement() {
        let k = Intrinsics::from_frame_size(1280, 720);
        let pts = body();
        for t in [Vector3::new(0.3, -0.1, 4.0), Vector3::new(-1.2, 0.4, 7.5), Vector3::new(0.0, 0.0, 2.0)] {
            let px: Vec<Vector2<f64>> = pts.iter().map(|p| k.project(&(p + t))).collect();
            let fit = place_in_camera(&pts, &px, &vec![1.0; 33], &k).unwrap();
            assert!((fit.translation_m - t).norm() < 1e-6, "{} vs {t}", fit.translation_m);
            assert!(fit.rms_px < 1e-6);
            // with ±1 px of deterministic noise: still within 1 cm
            let noisy: Vec<Vector2<f64>> = px.iter().enumerate().map(|(i, p)| p + Vector2::new(((i * 7919) % 13) as f64 / 6.0 - 1.0, ((i * 104729) % 11) as f64 / 5.0 - 1.0)).collect();
            let fit = place_in_camera(&pts, &noisy, &vec![1.0; 33], &k).unwrap();
            assert!((fit.translation_m - t).norm() < 0.01, "{} vs {t}", fit.translation_m);
        }
    }

    #[test]
    fn too_few_weighted_landmarks_give_no_placement() {
        let k = Intrinsics::from_frame_size(640, 480);
        let pts = body();
        let px: Vec<Vector2<f64>> = pts.iter().map(|p| k.project(&(p + Vector3::new(0.0, 0.0, 3.0)))).collect();
        let mut w = vec![0.0; 33];
        w[0] = 1.0;
        w[5] = 1.0;
        assert!(place_in_camera(&pts, &px, &w, &k).is_none());
    }

    #[test]
    fn the_default_focal_length_is_the_frame_diagonal() {
        let k = Intrinsics::from_frame_size(1920, 1080);
        assert!((k.focal_px - (1920f64.powi(2) + 1080f64.powi(2)).sqrt()).abs() < 1e-9);
        assert_eq!((k.cx_px, k.cy_px), (960.0, 540.0));
    }
}
