//! Convex hulls of a link's collision elements, for self-collision distances as MuJoCo sees them.
//!
//! MuJoCo collides the convex hull of each mesh; the G1's hulls have 400–5600 vertices, and a
//! support-function scan over them costs ~25 µs per distance query (parry's ConvexPolyhedron
//! scans every point). `ClimbingHull` finds the support point by hill climbing over the hull's
//! edge graph from the previous answer (a local maximum of a linear function on a convex
//! polytope is global), so GJK/EPA queries cost a few µs, as MuJoCo's own mesh graph does.

use std::cell::Cell;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::parry::math::{Pose, Rot3, Vector};
use rapier3d::parry::query::details::contact_support_map_support_map_with_params;
use rapier3d::parry::query::gjk::{GJKResult, VoronoiSimplex};
use rapier3d::parry::shape::{Ball, ConvexPolyhedron, Cylinder, SupportMap};

use super::RetargetError;
use crate::robot::CollisionShape;

/// A convex hull whose support point is found by hill climbing on its edge graph, from the
/// better of the previous answer and the support vertex of the nearest of 26 seed directions.
struct ClimbingHull {
    points: Vec<Vector>,
    /// Edge graph in compressed rows: the neighbours of vertex v are `adjacent[first[v]..first[v + 1]]`.
    first: Vec<u32>,
    adjacent: Vec<u32>,
    seeds: Vec<(Vector, u32)>,
    start: Cell<u32>,
}

impl ClimbingHull {
    fn new(hull: &ConvexPolyhedron) -> Self {
        let points = hull.points().to_vec();
        let mut neighbours = vec![Vec::new(); points.len()];
        for e in hull.edges() {
            let [a, b] = e.vertices;
            neighbours[a as usize].push(b);
            neighbours[b as usize].push(a);
        }
        let mut seeds = Vec::new();
        for x in -1i32..=1 {
            for y in -1i32..=1 {
                for z in -1i32..=1 {
                    if (x, y, z) == (0, 0, 0) {
                        continue;
                    }
                    let d = Vector::new(x as f32, y as f32, z as f32).normalize();
                    let best = (0..points.len()).max_by(|&a, &b| points[a].dot(d).total_cmp(&points[b].dot(d))).unwrap_or(0);
                    seeds.push((d, best as u32));
                }
            }
        }
        let mut first = Vec::with_capacity(points.len() + 1);
        let mut adjacent = Vec::new();
        for n in &neighbours {
            first.push(adjacent.len() as u32);
            adjacent.extend(n);
        }
        first.push(adjacent.len() as u32);
        Self { points, first, adjacent, seeds, start: Cell::new(0) }
    }
}

impl SupportMap for ClimbingHull {
    fn local_support_point(&self, dir: Vector) -> Vector {
        let seed = self.seeds.iter().max_by(|a, b| a.0.dot(dir).total_cmp(&b.0.dot(dir))).map_or(0, |s| s.1 as usize);
        let previous = self.start.get() as usize;
        let (mut at, mut best) = (seed, self.points[seed].dot(dir));
        let h_prev = self.points[previous].dot(dir);
        if h_prev > best {
            (at, best) = (previous, h_prev);
        }
        loop {
            let mut next = None;
            for &n in &self.adjacent[self.first[at] as usize..self.first[at + 1] as usize] {
                let h = self.points[n as usize].dot(dir);
                if h > best {
                    best = h;
                    next = Some(n as usize);
                }
            }
            match next {
                Some(n) => at = n,
                None => break,
            }
        }
        self.start.set(at as u32);
        self.points[at]
    }
}

fn pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation;
    Pose::from_parts(Vector::new(t.x as f32, t.y as f32, t.z as f32), Rot3::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32))
}

/// One convex part of a link: its shape and its pose in the link frame.
pub struct HullPart {
    pub link_from_part: Isometry3<f64>,
    shape: Box<dyn SupportMap>,
    /// Hull vertices (link frame) for the lowest-point query; empty for spheres and cylinders.
    points: Vec<Vector3<f64>>,
    /// Sphere / cylinder data for the lowest-point query: (centre a, centre b, radius).
    round: Option<(Vector3<f64>, Vector3<f64>, f64)>,
}

/// The closest approach of two parts: points on each (world) and the signed distance.
#[derive(Debug, Clone, Copy)]
pub struct PartContact {
    pub point_a: Vector3<f64>,
    pub point_b: Vector3<f64>,
    /// Unit normal pointing from part a toward part b.
    pub normal_ab: Vector3<f64>,
    /// Signed distance (negative = penetration depth), m.
    pub gap_m: f64,
}

impl HullPart {
    /// Parts of one link from its collision elements; `mirror` maps y → −y (a right link built
    /// from its left twin), `symmetric` adds the mirror image of the points (centre links).
    pub fn from_shapes(shapes: &[CollisionShape], mirror: bool, symmetric: bool, link: &str) -> Result<Vec<HullPart>, RetargetError> {
        let m = |v: &Vector3<f64>| if mirror { Vector3::new(v.x, -v.y, v.z) } else { *v };
        let flip = |v: &Vector3<f64>| Vector3::new(v.x, -v.y, v.z);
        let mut out = Vec::new();
        let mut points: Vec<Vector3<f64>> = Vec::new();
        let round = |a: Vector3<f64>, b: Vector3<f64>, r: f64, out: &mut Vec<HullPart>| {
            let axis = b - a;
            if axis.norm() < 1e-9 {
                out.push(HullPart { link_from_part: Isometry3::translation(a.x, a.y, a.z), shape: Box::new(Ball::new(r as f32)), points: Vec::new(), round: Some((a, a, r)) });
            } else {
                // parry cylinders run along their local y
                let rot = UnitQuaternion::rotation_between(&Vector3::y(), &axis).unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
                let c = (a + b) / 2.0;
                out.push(HullPart {
                    link_from_part: Isometry3::from_parts(Translation3::from(c), rot),
                    shape: Box::new(Cylinder::new((axis.norm() / 2.0) as f32, r as f32)),
                    points: Vec::new(),
                    round: Some((a, b, r)),
                });
            }
        };
        for s in shapes {
            match s {
                CollisionShape::Points(p) => points.extend(p.iter().map(m)),
                CollisionShape::Sphere { centre, radius_m } => {
                    round(m(centre), m(centre), *radius_m, &mut out);
                    if symmetric && centre.y.abs() > 1e-9 {
                        round(flip(centre), flip(centre), *radius_m, &mut out);
                    }
                }
                CollisionShape::Cylinder { a, b, radius_m } => {
                    round(m(a), m(b), *radius_m, &mut out);
                    if symmetric && (a.y.abs() > 1e-9 || b.y.abs() > 1e-9) {
                        round(flip(a), flip(b), *radius_m, &mut out);
                    }
                }
            }
        }
        if symmetric {
            let mirrored: Vec<Vector3<f64>> = points.iter().map(flip).collect();
            points.extend(mirrored);
        }
        if points.len() >= 4 {
            let pts: Vec<Vector> = points.iter().map(|p| Vector::new(p.x as f32, p.y as f32, p.z as f32)).collect();
            let hull = ConvexPolyhedron::from_convex_hull(&pts).ok_or_else(|| RetargetError::Input {
                reason: format!("link '{link}': its collision mesh ({} vertices) has no convex hull; fix: check the mesh file", points.len()),
            })?;
            let climbing = ClimbingHull::new(&hull);
            let verts = climbing.points.iter().map(|p| Vector3::new(p.x as f64, p.y as f64, p.z as f64)).collect();
            out.push(HullPart { link_from_part: Isometry3::identity(), shape: Box::new(climbing), points: verts, round: None });
        }
        Ok(out)
    }

    /// Closest approach to another part, or None when farther apart than `within` (m).
    /// `guess` holds the last separating direction found for this pair (in part a's frame): GJK
    /// starts from it, and it is updated, so a pair queried frame after frame converges in a
    /// step or two.
    pub fn contact(&self, world_from_link: &Isometry3<f64>, other: &HullPart, world_from_other: &Isometry3<f64>, within: f64, guess: &Cell<Option<Vector>>) -> Option<PartContact> {
        let wa = world_from_link * self.link_from_part;
        let wb = world_from_other * other.link_from_part;
        let pos12 = pose(&(wa.inverse() * wb));
        let mut simplex = VoronoiSimplex::new();
        let result = contact_support_map_support_map_with_params(&pos12, self.shape.as_ref(), other.shape.as_ref(), within as f32, &mut simplex, guess.get());
        let v = |x: Vector| Vector3::new(x.x as f64, x.y as f64, x.z as f64);
        match result {
            GJKResult::ClosestPoints(p1, p2_in_1, n1) => {
                guess.set(Some(n1));
                let dist = (p2_in_1 - p1).dot(n1) as f64;
                // both points are in part a's frame
                let point_a = (wa * nalgebra::Point3::from(v(p1))).coords;
                let point_b = (wa * nalgebra::Point3::from(v(p2_in_1))).coords;
                Some(PartContact { point_a, point_b, normal_ab: wa.rotation * v(n1), gap_m: dist })
            }
            GJKResult::NoIntersection(dir) => {
                guess.set(Some(dir));
                None
            }
            _ => None,
        }
    }

    /// The part's lowest point in the world and its height (m; a cylinder's is conservative: end centre − radius).
    pub fn lowest(&self, world_from_link: &Isometry3<f64>) -> (Vector3<f64>, f64) {
        match self.round {
            Some((a, b, r)) => {
                let (wa, wb) = (world_from_link * nalgebra::Point3::from(a), world_from_link * nalgebra::Point3::from(b));
                let low = if wa.z <= wb.z { wa.coords } else { wb.coords };
                (low - Vector3::new(0.0, 0.0, r), low.z - r)
            }
            None => {
                let low = self.points.iter().map(|p| (world_from_link * nalgebra::Point3::from(*p)).coords).min_by(|a, b| a.z.total_cmp(&b.z)).expect("a hull has points");
                (low, low.z)
            }
        }
    }
}
