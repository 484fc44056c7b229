//! The second contact engine: rapier3d's geometry (parry3d) with the MJCF's foot collision
//! geometry (meshes as convex hulls, spheres, capsules, boxes) against a ground half-space z ≥ 0.
//! rapier works in f32; at 1 m that is < 0.1 µm, far below the millimetre figures compared.

use nalgebra::Isometry3;
use rapier3d::parry::math::{Pose, Rot3, Vector};
use rapier3d::parry::query;
use rapier3d::parry::shape::{Ball, Capsule, ConvexPolyhedron, Cuboid, HalfSpace, Shape};

use super::ValidateError;
use crate::sim::{FootGeom, FootShape};

/// One foot's shapes in rapier, each with its pose in the foot body's frame.
pub struct RapierFoot {
    pub side: String,
    shapes: Vec<(Isometry3<f64>, Box<dyn Shape>)>,
}

fn pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation;
    Pose::from_parts(Vector::new(t.x as f32, t.y as f32, t.z as f32), Rot3::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32))
}

impl RapierFoot {
    /// Builds the feet from the MuJoCo geometry, grouped by side.
    pub fn from_geoms(geoms: &[FootGeom]) -> Result<Vec<RapierFoot>, ValidateError> {
        let mut feet: Vec<RapierFoot> = Vec::new();
        for g in geoms {
            let shape: Box<dyn Shape> = match &g.shape {
                FootShape::Sphere { radius_m } => Box::new(Ball::new(*radius_m as f32)),
                FootShape::Capsule { radius_m, half_length_m } => Box::new(Capsule::new_z(*half_length_m as f32, *radius_m as f32)),
                FootShape::Box { half_extents_m: h } => Box::new(Cuboid::new(Vector::new(h.x as f32, h.y as f32, h.z as f32))),
                FootShape::Mesh { vertices } => {
                    let pts: Vec<Vector> = vertices.iter().map(|p| Vector::new(p.x as f32, p.y as f32, p.z as f32)).collect();
                    Box::new(ConvexPolyhedron::from_convex_hull(&pts).ok_or_else(|| ValidateError::Geometry {
                        reason: format!("foot mesh '{}' has no convex hull ({} vertices)", g.geom, vertices.len()),
                    })?)
                }
            };
            match feet.iter_mut().find(|f| f.side == g.side) {
                Some(f) => f.shapes.push((g.foot_from_geom, shape)),
                None => feet.push(RapierFoot { side: g.side.clone(), shapes: vec![(g.foot_from_geom, shape)] }),
            }
        }
        Ok(feet)
    }

    /// Closest signed distance (m) of the foot to the ground half-space, or +∞ when every shape is
    /// farther than `prediction_m`. Negative = penetration depth.
    pub fn ground_distance_m(&self, world_from_foot: &Isometry3<f64>, prediction_m: f64) -> f64 {
        let ground = HalfSpace::new(Vector::new(0.0, 0.0, 1.0));
        let ground_pose = Pose::IDENTITY;
        let mut best = f64::INFINITY;
        for (foot_from_geom, shape) in &self.shapes {
            let p = pose(&(world_from_foot * foot_from_geom));
            if let Ok(Some(c)) = query::contact(&ground_pose, &ground, &p, shape.as_ref(), prediction_m as f32) {
                best = best.min(c.dist as f64);
            }
        }
        best
    }
}
