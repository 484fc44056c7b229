//! Robot geometry the mapping needs, measured by FK at the zero pose: leg and arm lengths, the
//! hip and shoulder placement, and the sole (its centre and points).

use nalgebra::{Isometry3, Vector3};

use super::RetargetError;
use crate::robot::{CollisionMeshes, RobotConfig, RobotModel};

/// Robot geometry the mapping needs, from FK at the zero pose.
pub struct RobotDims {
    pub leg_m: f64,
    pub arm_m: f64,
    pub upper_arm_m: f64,
    pub forearm_m: f64,
    /// Pelvis origin relative to the hip centre, in the pelvis frame.
    pub pelvis_from_hip_centre: Vector3<f64>,
    /// Sole centre in the foot link frame, and the sole points relative to it.
    pub sole_centre: Vector3<f64>,
    pub sole_points: Vec<Vector3<f64>>,
    /// The sole points on their convex hull: the lowest sole point at any pose is one of them
    /// (`lowest_sole_z` runs in the solve's inner loop; the rest of the mesh's bottom is inside).
    pub sole_extremes: Vec<Vector3<f64>>,
    /// Half the hip-centre distance (m).
    pub half_hip_m: f64,
    /// The torso link's origin (the waist pivot) in the pelvis frame, and each shoulder (left,
    /// right) in the torso frame, at the zero pose: the arms hang from the robot's own shoulders.
    pub torso_in_pelvis: Vector3<f64>,
    pub shoulder_in_torso: [Vector3<f64>; 2],
}

impl RobotDims {
    pub fn measure(model: &RobotModel, robot: &RobotConfig, meshes: &CollisionMeshes) -> Result<Self, RetargetError> {
        let poses = model.forward_kinematics(&Isometry3::identity(), &vec![0.0; model.dof()])?;
        let at = |name: &str| -> Result<Vector3<f64>, RetargetError> { Ok(poses[model.link_id(name)?].translation.vector) };
        let foot = robot.feet.first().ok_or(RetargetError::Input { reason: "robot.toml has no feet".into() })?;
        // the sole: the foot mesh's vertices within 5 mm of its bottom and the sphere bottoms; the
        // sole centre is the spheres' mean at the lowest height of either
        let n = foot.sole_spheres.len() as f64;
        let mut centre = foot.sole_spheres.iter().fold(Vector3::zeros(), |a, s| a + Vector3::from(s.center_in_foot)) / n;
        let mesh = meshes.vertices(&foot.body)?;
        let mut sole: Vec<Vector3<f64>> = foot.sole_spheres.iter().map(|s| Vector3::new(s.center_in_foot[0], s.center_in_foot[1], s.center_in_foot[2] - s.radius_m)).collect();
        let mesh_low = mesh.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
        sole.extend(mesh.iter().filter(|v| v.z < mesh_low + 0.005).copied());
        centre.z = sole.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
        let sole_points: Vec<Vector3<f64>> = sole.iter().map(|v| v - centre).collect();
        let sole_extremes = hull_vertices(&sole_points);
        let hip = at("left_hip_roll_link")?;
        let knee = at("left_knee_link")?;
        let ankle = at("left_ankle_roll_link")?;
        let hip_r = at("right_hip_roll_link")?;
        let shoulder = at("left_shoulder_roll_link")?;
        let elbow = at("left_elbow_link")?;
        let wrist = at("left_wrist_yaw_link")?;
        Ok(RobotDims {
            leg_m: (hip - knee).norm() + (knee - ankle).norm() - centre.z,
            arm_m: (shoulder - elbow).norm() + (elbow - wrist).norm(),
            upper_arm_m: (shoulder - elbow).norm(),
            forearm_m: (elbow - wrist).norm(),
            pelvis_from_hip_centre: -(hip + hip_r) / 2.0,
            sole_centre: centre,
            sole_points,
            sole_extremes,
            half_hip_m: (hip - hip_r).norm() / 2.0,
            torso_in_pelvis: at("torso_link")?,
            shoulder_in_torso: [shoulder - at("torso_link")?, at("right_shoulder_roll_link")? - at("torso_link")?],
        })
    }
}

impl RobotDims {
    /// The lowest sole point's height over the feet at these link poses (m): `foot_links` holds
    /// each foot's link and the y sign of its sole points (the right sole mirrors the left).
    pub fn lowest_sole_z(&self, poses: &[Isometry3<f64>], foot_links: &[(usize, f64)]) -> f64 {
        let mut lowest = f64::INFINITY;
        for &(link, mirror) in foot_links {
            for p in &self.sole_extremes {
                let v = self.sole_centre + p;
                lowest = lowest.min((poses[link] * nalgebra::Point3::new(v.x, mirror * v.y, v.z)).z);
            }
        }
        lowest
    }
}

/// The points of `points` that are vertices of their convex hull (all of them when the hull
/// cannot be built, e.g. fewer than four points or all in a plane). The originals are kept, not
/// the hull's copies, so a query over them gives the same numbers as over every point.
fn hull_vertices(points: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    let as_parry: Vec<parry3d_f64::math::Vector> = points.iter().map(|p| parry3d_f64::math::Vector::new(p.x, p.y, p.z)).collect();
    let Ok((vertices, _)) = parry3d_f64::transformation::try_convex_hull(&as_parry) else { return points.to_vec() };
    let mut kept: Vec<Vector3<f64>> = vertices
        .iter()
        .map(|v| {
            let v = Vector3::new(v.x, v.y, v.z);
            *points.iter().min_by(|a, b| (*a - v).norm_squared().total_cmp(&(*b - v).norm_squared())).expect("a hull has points")
        })
        .collect();
    kept.sort_by(|a, b| a.iter().zip(b.iter()).map(|(x, y)| x.total_cmp(y)).find(|o| o.is_ne()).unwrap_or(std::cmp::Ordering::Equal));
    kept.dedup();
    if kept.len() < 4 { points.to_vec() } else { kept }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn the_lowest_point_at_any_tilt_is_one_of_the_hull_vertices() {
        // a 2 cm slab of scattered points: the hull's vertices alone give every pose's minimum
        let points: Vec<Vector3<f64>> = (0..400).map(|i| {
            let t = i as f64;
            Vector3::new((t * 0.618).fract() * 0.2 - 0.1, (t * 0.414).fract() * 0.08 - 0.04, (t * 0.732).fract() * 0.02)
        }).collect();
        let extremes = hull_vertices(&points);
        assert!(extremes.len() < points.len() / 2, "{} of {}", extremes.len(), points.len());
        for k in 0..200 {
            let a = k as f64 * 0.37;
            let r = UnitQuaternion::from_euler_angles(0.6 * a.sin(), 0.6 * (1.3 * a).cos(), a);
            let low = |set: &[Vector3<f64>]| set.iter().map(|p| (r * p).z).fold(f64::INFINITY, f64::min);
            assert_eq!(low(&extremes), low(&points));
        }
    }
}
