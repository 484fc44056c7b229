//! Self-collision and floor proxies for retargeting: bounding capsules per link (`retarget.capsules_per_link`, default one), fitted to
//! slices of the link's URDF collision mesh (spheres and cylinders taken as they are) (principal axis of each slice's vertices; radius =
//! the largest vertex distance from the axis segment, so the capsules contain the mesh).

use nalgebra::{Isometry3, Point3, SymmetricEigen, Vector3};

use crate::robot::{CollisionShape, LinkId};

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

/// Closest points of two segments (p on the first, q on the second), in closed form: the
/// unconstrained line–line parameters clamped to [0, 1], each re-projected once (Ericson,
/// Real-Time Collision Detection, §5.1.9), with the degenerate (point) segments handled.
pub fn closest_points(a0: &Vector3<f64>, a1: &Vector3<f64>, b0: &Vector3<f64>, b1: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let (d1, d2, r) = (a1 - a0, b1 - b0, a0 - b0);
    let (aa, ee, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    const EPS: f64 = 1e-18;
    let (s, t) = if aa <= EPS && ee <= EPS {
        (0.0, 0.0)
    } else if aa <= EPS {
        (0.0, (f / ee).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if ee <= EPS {
            ((-c / aa).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = aa * ee - b * b;
            let mut s = if denom > EPS { ((b * f - c * ee) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t = (b * s + f) / ee;
            if t < 0.0 {
                t = 0.0;
                s = (-c / aa).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / aa).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (a0 + d1 * s, b0 + d2 * t)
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
    /// Bounding capsules of a link's collision elements: the mesh vertices split into `slices`
    /// equal groups along their principal axis, one capsule per group (a boxy torso becomes a
    /// stack of slim capsules instead of one fat one); a sphere is a capsule of zero length; a
    /// cylinder the capsule on its axis with its radius (which contains it). With `symmetric`,
    /// the elements' mirror image (y → −y) is added first: a centre link (torso, pelvis) then gets
    /// a mirror-symmetric bound, as the retarget's mirror symmetry needs.
    pub fn fit(link: LinkId, name: &str, shapes: &[CollisionShape], slices: usize, symmetric: bool) -> Vec<Self> {
        let mirror = |v: &Vector3<f64>| Vector3::new(v.x, -v.y, v.z);
        let mut verts = Vec::new();
        let mut out = Vec::new();
        for shape in shapes {
            let mut caps = Vec::new();
            match shape {
                CollisionShape::Points(p) => verts.extend(p),
                CollisionShape::Sphere { centre, radius_m } => caps.push((*centre, *centre, *radius_m)),
                CollisionShape::Cylinder { a, b, radius_m } => caps.push((*a, *b, *radius_m)),
            }
            for (a, b, radius_m) in caps {
                if symmetric && (a.y.abs() > 1e-9 || b.y.abs() > 1e-9) {
                    out.push(Self { link, name: name.to_string(), a: mirror(&a), b: mirror(&b), radius_m });
                }
                out.push(Self { link, name: name.to_string(), a, b, radius_m });
            }
        }
        if symmetric {
            let mirrored: Vec<Vector3<f64>> = verts.iter().map(mirror).collect();
            verts.extend(mirrored);
        }
        let slices = slices.max(1);
        if verts.len() >= 4 * slices {
            let (c, u) = principal_axis(&verts);
            verts.sort_by(|a, b| (a - c).dot(&u).total_cmp(&(b - c).dot(&u)));
            let per = verts.len().div_ceil(slices);
            for group in verts.chunks(per) {
                let (a, b, radius_m) = bounding_capsule(group);
                out.push(Self { link, name: name.to_string(), a, b, radius_m });
            }
        } else if !verts.is_empty() {
            let (a, b, radius_m) = bounding_capsule(&verts);
            out.push(Self { link, name: name.to_string(), a, b, radius_m });
        }
        out
    }

    /// The same capsule mirrored (y → −y in the link frame) onto another link.
    pub fn mirrored_onto(&self, link: LinkId, name: &str) -> Self {
        Self { link, name: name.to_string(), a: Vector3::new(self.a.x, -self.a.y, self.a.z), b: Vector3::new(self.b.x, -self.b.y, self.b.z), radius_m: self.radius_m }
    }

    /// The segment in the world at the given link poses.
    pub fn world(&self, poses: &[Isometry3<f64>]) -> (Vector3<f64>, Vector3<f64>) {
        let t = &poses[self.link];
        ((t * Point3::from(self.a)).coords, (t * Point3::from(self.b)).coords)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Segment distances from the closed form equal a dense search over both parameters.
    #[test]
    fn closest_points_match_a_dense_search() {
        let mut seed = 7u64;
        let mut r = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for case in 0..200 {
            let mut v = || Vector3::new(r(), r(), r());
            let (a0, mut a1, b0, mut b1) = (v(), v(), v(), v());
            if case % 10 == 0 {
                a1 = a0; // a point
            }
            if case % 7 == 0 {
                b1 = b0 + (a1 - a0) * 0.5; // parallel
            }
            let (p, q) = closest_points(&a0, &a1, &b0, &b1);
            let exact = (p - q).norm();
            let mut best = f64::INFINITY;
            for i in 0..=200 {
                for j in 0..=200 {
                    let (s, t) = (i as f64 / 200.0, j as f64 / 200.0);
                    best = best.min((a0 + (a1 - a0) * s - b0 - (b1 - b0) * t).norm());
                }
            }
            assert!(exact <= best + 1e-12, "case {case}: closed form {exact} > search {best}");
            assert!(best - exact < 0.02, "case {case}: closed form {exact} far below search {best}");
        }
    }
}
