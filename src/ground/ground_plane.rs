//! The ground plane from the people's feet, in the camera frame: height(p) = n·p + d (n the unit
//! up direction, d the camera's height above the ground).
//!
//! Fit: per (track, frame) the foot point lowest along the current n; Cauchy-weighted total least
//! squares (scale `robust_scale_m`: swing feet and jumps are outliers above the plane), with a
//! prior pulling n toward the people's mean body axis u: n = smallest eigenvector of
//! C + λ·(I − u·uᵀ), λ = `up_prior_m`². C is the within-person covariance (each person's points
//! about their own mean): an offset between people is what a depth error makes, and must not
//! tilt the ground. d is the point-weighted median of the people's own offsets. One person
//! walking a straight line leaves the tilt about the line to the prior.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// One track-frame's foot points (camera frame, m): the lowest is its ground candidate.
pub type FootPoints = Vec<Vector3<f64>>;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GroundPlane {
    /// Up, unit, in the camera frame (OpenCV axes).
    pub up_in_camera: [f64; 3],
    /// The camera's height above the ground (m).
    pub camera_height_m: f64,
    /// How far the camera looks down from the horizontal (rad) and its roll (rad).
    pub camera_pitch_down_rad: f64,
    pub camera_roll_rad: f64,
    /// RMS distance of the inlier foot points from the plane (m) and how many were used.
    pub inlier_rms_m: f64,
    pub points: usize,
}

impl GroundPlane {
    pub fn up(&self) -> Vector3<f64> {
        Vector3::from(self.up_in_camera)
    }

    /// Height of a camera-frame point above the ground (m).
    pub fn height(&self, p: &Vector3<f64>) -> f64 {
        self.up().dot(p) + self.camera_height_m
    }

    /// The world frame: Z up, X the camera's forward direction laid on the ground, the origin
    /// under `origin_in_camera` (the first tracked pelvis).
    pub fn world_from_camera(&self, origin_in_camera: &Vector3<f64>) -> Isometry3<f64> {
        let z = self.up();
        let forward = Vector3::z();
        let mut x = forward - z * z.dot(&forward);
        if x.norm() < 1e-6 {
            x = Vector3::x() - z * z.x; // camera looking straight down: X along the image's x
        }
        let x = x.normalize();
        let y = z.cross(&x);
        let world_from_camera_rot = Rotation3::from_matrix_unchecked(Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]));
        let origin = origin_in_camera - z * self.height(origin_in_camera);
        let t = -(world_from_camera_rot * origin);
        Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from_rotation_matrix(&world_from_camera_rot))
    }
}

/// Fit settings (from `GroundSection`).
#[derive(Debug, Clone, Copy)]
pub struct PlaneFit {
    pub robust_scale_m: f64,
    pub up_prior_m: f64,
    pub iterations: usize,
}

/// Fits the plane to `groups` (each tagged with its person); `None` with fewer than 3 candidate
/// points.
pub fn fit_ground_plane(groups: &[(usize, FootPoints)], body_up: &Vector3<f64>, fit: &PlaneFit) -> Option<GroundPlane> {
    let u = body_up.try_normalize(1e-9)?;
    let person: Vec<usize> = groups.iter().filter(|g| !g.1.is_empty()).map(|g| g.0).collect();
    let groups: Vec<&FootPoints> = groups.iter().filter(|g| !g.1.is_empty()).map(|g| &g.1).collect();
    if groups.len() < 3 {
        return None;
    }
    let people: Vec<usize> = {
        let mut p = person.clone();
        p.sort_unstable();
        p.dedup();
        p
    };
    let mut n = u;
    // start from the lowest points along u, d from their median
    let mut d = {
        let mut h: Vec<f64> = groups.iter().map(|g| lowest(g, &n).1).collect();
        -crate::body::median(&mut h).unwrap_or(0.0)
    };
    let lambda = fit.up_prior_m * fit.up_prior_m;
    let mut rms = 0.0;
    for _ in 0..fit.iterations.max(1) {
        let pts: Vec<Vector3<f64>> = groups.iter().map(|g| lowest(g, &n).0).collect();
        let w: Vec<f64> = pts.iter().map(|p| 1.0 / (1.0 + ((n.dot(p) + d) / fit.robust_scale_m).powi(2))).collect();
        let wsum: f64 = w.iter().sum();
        // each person's weighted mean, and the covariance about them
        let means: Vec<(Vector3<f64>, f64)> = people
            .iter()
            .map(|&k| {
                let (sum, ws) = pts.iter().zip(&w).zip(&person).filter(|(_, q)| **q == k).fold((Vector3::zeros(), 0.0), |(s, ws), ((p, wi), _)| (s + p * *wi, ws + wi));
                (sum / ws.max(1e-12), ws)
            })
            .collect();
        let mean_of = |k: usize| means[people.binary_search(&k).expect("known person")].0;
        let mut c = Matrix3::zeros();
        for ((p, wi), k) in pts.iter().zip(&w).zip(&person) {
            let q = p - mean_of(*k);
            c += *wi * q * q.transpose();
        }
        c /= wsum;
        c += lambda * (Matrix3::identity() - u * u.transpose());
        let eig = c.symmetric_eigen();
        let k = (0..3).min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b])).expect("3 eigenvalues");
        n = eig.eigenvectors.column(k).into_owned().normalize();
        if n.dot(&u) < 0.0 {
            n = -n;
        }
        // d: the weighted median of the people's offsets
        let mut offsets: Vec<(f64, f64)> = means.iter().map(|(m, ws)| (-n.dot(m), *ws)).collect();
        offsets.sort_by(|a, b| a.0.total_cmp(&b.0));
        let half = offsets.iter().map(|o| o.1).sum::<f64>() / 2.0;
        let mut acc = 0.0;
        d = offsets.iter().find(|o| {
            acc += o.1;
            acc >= half
        }).map(|o| o.0).unwrap_or(0.0);
        let inliers: Vec<f64> = pts.iter().map(|p| n.dot(p) + d).filter(|r| r.abs() < 3.0 * fit.robust_scale_m).collect();
        rms = (inliers.iter().map(|r| r * r).sum::<f64>() / inliers.len().max(1) as f64).sqrt();
    }
    let forward = Vector3::z();
    Some(GroundPlane {
        up_in_camera: n.into(),
        camera_height_m: d,
        camera_pitch_down_rad: (-n.dot(&forward)).clamp(-1.0, 1.0).asin(),
        camera_roll_rad: n.dot(&Vector3::x()).clamp(-1.0, 1.0).asin(),
        inlier_rms_m: rms,
        points: groups.len(),
    })
}

/// The point lowest along `up` and its projection.
fn lowest(points: &[Vector3<f64>], up: &Vector3<f64>) -> (Vector3<f64>, f64) {
    points.iter().map(|p| (*p, up.dot(p))).min_by(|a, b| a.1.total_cmp(&b.1)).expect("non-empty group")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A camera 1.6 m up, pitched down 20°; feet of people on the floor at known places.
    fn camera_and_floor() -> (Vector3<f64>, f64) {
        let pitch: f64 = 20f64.to_radians();
        // camera axes y down, z forward; looking down by `pitch`: up·z = −sin, up·y = −cos
        let up = Vector3::new(0.0, -pitch.cos(), -pitch.sin());
        (up, 1.6)
    }

    /// Camera-frame point of a floor point at lateral x, distance along the floor `ahead`, height h.
    fn on_floor(up: &Vector3<f64>, cam_h: f64, x: f64, ahead: f64, h: f64) -> Vector3<f64> {
        let z = up;
        let fwd = (Vector3::z() - z * z.z).normalize();
        let side = fwd.cross(z);
        // camera at height cam_h: floor point = −cam_h·up + ahead·fwd + x·(−side) + h·up
        -z * cam_h + fwd * ahead - side * x + z * h
    }

    #[test]
    fn feet_of_people_walking_across_give_the_camera_height_and_pitch() {
        let (up, h) = camera_and_floor();
        let mut groups = Vec::new();
        for i in 0..60 {
            let x = -2.0 + 0.07 * i as f64;
            // stance foot on the floor, swing foot 5–15 cm up; a second person further away
            groups.push((0, vec![on_floor(&up, h, x, 3.0 + 0.05 * i as f64, 0.0), on_floor(&up, h, x + 0.3, 3.1 + 0.05 * i as f64, 0.05 + 0.1 * (i % 3) as f64)]));
            groups.push((1, vec![on_floor(&up, h, -x, 7.0, 0.02 * ((i % 2) as f64)), on_floor(&up, h, -x, 7.2, 0.2)]));
        }
        // a jump frame: both feet up (an outlier above the floor)
        groups.push((0, vec![on_floor(&up, h, 0.0, 4.0, 0.4), on_floor(&up, h, 0.2, 4.0, 0.45)]));
        let fit = PlaneFit { robust_scale_m: 0.05, up_prior_m: 0.05, iterations: 5 };
        // the body axis prior deliberately 5° off the truth: the near walker's feet, spread 3 m
        // toward the camera, win
        let prior = Rotation3::from_axis_angle(&Vector3::x_axis(), 5f64.to_radians()) * up;
        let g = fit_ground_plane(&groups, &prior, &fit).unwrap();
        assert!((g.camera_height_m - h).abs() < 0.02, "{g:?}");
        assert!((g.camera_pitch_down_rad - 20f64.to_radians()).abs() < 0.01, "{g:?}");
        assert!(g.up().angle(&up) < 0.01);
        // the world frame puts a floor point at z = 0 and the origin under the given point
        let o = on_floor(&up, h, 0.5, 5.0, 0.9);
        let w = g.world_from_camera(&o);
        let p = w * nalgebra::Point3::from(on_floor(&up, h, 1.0, 6.0, 0.0));
        assert!(p.z.abs() < 0.02, "{p}");
        let origin = w * nalgebra::Point3::from(o);
        assert!(origin.x.abs() < 1e-9 && origin.y.abs() < 1e-9 && (origin.z - 0.9).abs() < 0.02, "{origin}");
    }

    #[test]
    fn one_person_on_a_straight_line_takes_the_tilt_about_the_line_from_the_body_axis() {
        let (up, h) = camera_and_floor();
        let groups: Vec<(usize, FootPoints)> = (0..80).map(|i| (0, vec![on_floor(&up, h, -2.0 + 0.05 * i as f64, 5.0, 0.0)])).collect();
        let fit = PlaneFit { robust_scale_m: 0.05, up_prior_m: 0.05, iterations: 5 };
        let g = fit_ground_plane(&groups, &up, &fit).unwrap();
        assert!(g.up().angle(&up) < 1e-3 && (g.camera_height_m - h).abs() < 1e-3, "{g:?}");
        assert!(fit_ground_plane(&groups[..2], &up, &fit).is_none());
    }
}
