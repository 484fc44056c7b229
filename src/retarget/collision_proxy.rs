//! Self-collision and floor proxies for retargeting: a few bounding capsules per link, fitted to
//! slices of the link's URDF collision mesh (principal axis of each slice's vertices; radius =
//! the largest vertex distance from the axis segment, so the capsules contain the mesh).

use nalgebra::{Isometry3, Point3, SymmetricEigen, Vector3};

use super::RetargetError;
use crate::robot::{CollisionMeshes, LinkId, RobotModel};

/// A capsule fixed on a link: segment a–b (link frame) and radius.
#[derive(Debug, Clone)]
pub struct LinkCapsule {
    pub link: LinkId,
    pub name: String,
    pub a: Vector3<f64>,
    pub b: Vector3<f64>,
    pub radius_m: f64,
}

fn closest_on_segment(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let ab = b - a;
    let t = if ab.norm_squared() < 1e-18 { 0.0 } else { ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0) };
    a + ab * t
}

/// Closest points of two segments (p on the first, q on the second), by alternating projection
/// from the midpoints (exact for the 3D segment pairs met here within a few steps).
pub fn closest_points(a0: &Vector3<f64>, a1: &Vector3<f64>, b0: &Vector3<f64>, b1: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let mut p = (a0 + a1) / 2.0;
    let mut q = closest_on_segment(&p, b0, b1);
    for _ in 0..8 {
        p = closest_on_segment(&q, a0, a1);
        q = closest_on_segment(&p, b0, b1);
    }
    (p, q)
}

/// Principal axis (unit) and centroid of a point set.
fn principal_axis(verts: &[Vector3<f64>]) -> (Vector3<f64>, Vector3<f64>) {
    let n = verts.len() as f64;
    let c = verts.iter().sum::<Vector3<f64>>() / n;
    let cov = verts.iter().fold(nalgebra::Matrix3::zeros(), |m, v| m + (v - c) * (v - c).transpose()) / n;
    let eig = SymmetricEigen::new(cov);
    let k = eig.eigenvalues.imax();
    (c, eig.eigenvectors.column(k).into())
}

/// The bounding capsule of a point set along its principal axis.
fn bounding_capsule(verts: &[Vector3<f64>]) -> (Vector3<f64>, Vector3<f64>, f64) {
    let (c, u) = principal_axis(verts);
    let (tmin, tmax) = verts.iter().map(|v| (v - c).dot(&u)).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| (lo.min(t), hi.max(t)));
    let r_line = verts.iter().map(|v| ((v - c) - u * (v - c).dot(&u)).norm()).fold(0.0, f64::max);
    // shorten the segment by the radius at each end (the hemispheres cover the ends) …
    let (t0, t1) = if tmax - tmin > 2.0 * r_line { (tmin + r_line, tmax - r_line) } else { ((tmin + tmax) / 2.0, (tmin + tmax) / 2.0) };
    let (a, b) = (c + u * t0, c + u * t1);
    // … and take the radius that really contains every vertex
    let r = verts.iter().map(|v| (v - closest_on_segment(v, &a, &b)).norm()).fold(0.0, f64::max);
    (a, b, r)
}

impl LinkCapsule {
    /// Bounding capsules of a link's collision mesh: the vertices split into `slices` equal
    /// groups along the mesh's principal axis, one capsule per group (a boxy torso becomes a
    /// stack of slim capsules instead of one fat one). Empty when the link has no mesh.
    /// With `symmetric`, the mesh's mirror image (y → −y) is added first: a centre link (torso,
    /// pelvis) then gets a mirror-symmetric bound, as the retarget's mirror symmetry needs.
    pub fn fit(model: &RobotModel, meshes: &CollisionMeshes, name: &str, slices: usize, symmetric: bool) -> Result<Vec<Self>, RetargetError> {
        let mut verts = meshes.vertices(name)?;
        if symmetric {
            let mirrored: Vec<Vector3<f64>> = verts.iter().map(|v| Vector3::new(v.x, -v.y, v.z)).collect();
            verts.extend(mirrored);
        }
        let slices = slices.max(1);
        if verts.len() < 4 * slices {
            return Ok(Vec::new());
        }
        let link = model.link_id(name)?;
        let (c, u) = principal_axis(&verts);
        let mut sorted = verts.clone();
        sorted.sort_by(|a, b| (a - c).dot(&u).total_cmp(&(b - c).dot(&u)));
        let per = sorted.len().div_ceil(slices);
        Ok(sorted
            .chunks(per)
            .map(|group| {
                let (a, b, radius_m) = bounding_capsule(group);
                Self { link, name: name.to_string(), a, b, radius_m }
            })
            .collect())
    }

    /// The segment in the world at the given link poses.
    pub fn world(&self, poses: &[Isometry3<f64>]) -> (Vector3<f64>, Vector3<f64>) {
        let t = &poses[self.link];
        ((t * Point3::from(self.a)).coords, (t * Point3::from(self.b)).coords)
    }
}
