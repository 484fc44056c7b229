//! Convex hulls of a link's collision elements, for self-collision distances as MuJoCo sees them.
//!
//! MuJoCo collides the convex hull of each mesh; the G1's hulls have 400–5600 vertices, and a
//! support-function scan over them costs ~25 µs per distance query (parry's ConvexPolyhedron
//! scans every point). `ClimbingHull` looks the direction up in a cube map of precomputed
//! support vertices (6 faces × 8 × 8 cells) and hill-climbs the hull's edge graph from there (a
//! local maximum of a linear function on a convex polytope is global), as MuJoCo's mesh graph
//! does. The answer depends on the direction only, and a mirrored hull (right from left) keeps
//! the vertex numbering, so mirrored queries give exactly mirrored answers.

use std::cell::Cell;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose, Rot3, Vector};
use parry3d_f64::query::epa::EPA;
use parry3d_f64::query::gjk::{CsoPoint, VoronoiSimplex};
use parry3d_f64::shape::{Ball, ConvexPolyhedron, Cylinder, SupportMap};

use super::RetargetError;
use super::hull_cache::{HullCache, fnv1a};
use crate::robot::CollisionShape;

/// Cells per cube-map face side (even, so the y-mirror maps cells onto cells).
const CELLS: usize = 8;

/// Tag of the cached hull format (bump when `ClimbingHull` changes).
const FORMAT: u64 = 0x4d494d49_48554c31; // "MIMIHUL1"

/// The cube-map cell of a direction: face (major axis and sign), then two in-face indices.
fn cell_of(d: Vector) -> usize {
    let (ax, ay, az) = (d.x.abs(), d.y.abs(), d.z.abs());
    let (axis, m, u, v) = if ax >= ay && ax >= az { (0, ax, d.y, d.z) } else if ay >= az { (1, ay, d.x, d.z) } else { (2, az, d.x, d.y) };
    let negative = [d.x, d.y, d.z][axis] < 0.0;
    let index = |c: f64| ((((c / m.max(f64::MIN_POSITIVE)) + 1.0) * 0.5 * CELLS as f64) as usize).min(CELLS - 1);
    ((axis * 2 + negative as usize) * CELLS + index(u)) * CELLS + index(v)
}

/// The centre direction of a cube-map cell.
fn cell_direction(cell: usize) -> Vector {
    let (face, rest) = (cell / (CELLS * CELLS), cell % (CELLS * CELLS));
    let (axis, sign) = (face / 2, if face % 2 == 1 { -1.0 } else { 1.0 });
    let centre = |i: usize| (i as f64 + 0.5) / CELLS as f64 * 2.0 - 1.0;
    let (u, v) = (centre(rest / CELLS), centre(rest % CELLS));
    match axis {
        0 => Vector::new(sign, u, v),
        1 => Vector::new(u, sign, v),
        _ => Vector::new(u, v, sign),
    }
}

/// The cell that the y-mirror of a cell's directions falls in.
fn mirrored_cell(cell: usize) -> usize {
    let (face, rest) = (cell / (CELLS * CELLS), cell % (CELLS * CELLS));
    let (iu, iv) = (rest / CELLS, rest % CELLS);
    match face / 2 {
        0 => (face * CELLS + (CELLS - 1 - iu)) * CELLS + iv,   // u = y
        1 => ((face ^ 1) * CELLS + iu) * CELLS + iv,           // the ±y faces swap
        _ => (face * CELLS + iu) * CELLS + (CELLS - 1 - iv),   // v = y
    }
}

/// A convex hull whose support point is found by hill climbing on its edge graph from a
/// cube-map start vertex.
#[derive(Clone)]
struct ClimbingHull {
    points: Vec<Vector>,
    /// Edge graph in compressed rows: the neighbours of vertex v are `adjacent[first[v]..first[v + 1]]`.
    first: Vec<u32>,
    adjacent: Vec<u32>,
    /// Support vertex of each cube-map cell's centre direction.
    start: Vec<u32>,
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
        let mut first = Vec::with_capacity(points.len() + 1);
        let mut adjacent = Vec::new();
        for n in &neighbours {
            first.push(adjacent.len() as u32);
            adjacent.extend(n);
        }
        first.push(adjacent.len() as u32);
        let mut me = Self { points, first, adjacent, start: Vec::new() };
        // fill the cube map by exhaustive search, so it is exact (6·64 scans, once)
        me.start = (0..6 * CELLS * CELLS)
            .map(|c| {
                let d = cell_direction(c);
                (0..me.points.len()).fold(0u32, |best, i| if me.points[i].dot(d) > me.points[best as usize].dot(d) { i as u32 } else { best })
            })
            .collect();
        me
    }

    /// The hull of `points`, from the cache when it holds it (built and stored otherwise).
    fn of_points(points: &[Vector], cache: Option<&HullCache>) -> Option<Self> {
        let key = fnv1a([FORMAT, CELLS as u64, points.len() as u64].into_iter().chain(points.iter().flat_map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])));
        if let Some(h) = cache.and_then(|c| c.load(key)).and_then(|b| Self::from_bytes(&b, points.len())) {
            return Some(h);
        }
        let hull = Self::new(&ConvexPolyhedron::from_convex_hull(points)?);
        if let Some(c) = cache {
            c.store(key, &hull.to_bytes(points.len()));
        }
        Some(hull)
    }

    /// Little-endian: format tag, input vertex count, then each array as a length and its items.
    fn to_bytes(&self, input_points: usize) -> Vec<u8> {
        let mut out = Vec::new();
        let mut word = |w: u64| out.extend_from_slice(&w.to_le_bytes());
        word(FORMAT);
        word(input_points as u64);
        word(self.points.len() as u64);
        for p in &self.points {
            for c in [p.x, p.y, p.z] {
                word(c.to_bits());
            }
        }
        for list in [&self.first, &self.adjacent, &self.start] {
            word(list.len() as u64);
            for v in list.iter() {
                word(*v as u64);
            }
        }
        out
    }

    /// The inverse of `to_bytes`; None unless every size checks out.
    fn from_bytes(bytes: &[u8], input_points: usize) -> Option<Self> {
        let mut words = bytes.chunks_exact(8).map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")));
        if bytes.len() % 8 != 0 || words.next()? != FORMAT || words.next()? != input_points as u64 {
            return None;
        }
        let n = words.next()? as usize;
        let mut points = Vec::with_capacity(n);
        for _ in 0..n {
            points.push(Vector::new(f64::from_bits(words.next()?), f64::from_bits(words.next()?), f64::from_bits(words.next()?)));
        }
        let mut list = |max: usize| -> Option<Vec<u32>> {
            let len = words.next()? as usize;
            let v: Vec<u32> = (0..len).map(|_| words.next().map(|w| w as u32)).collect::<Option<_>>()?;
            v.iter().all(|x| (*x as usize) <= max).then_some(v)
        };
        let (first, adjacent, start) = (list(usize::MAX)?, list(n.saturating_sub(1))?, list(n.saturating_sub(1))?);
        let consistent = first.len() == n + 1 && first.windows(2).all(|w| w[0] <= w[1]) && *first.last()? as usize == adjacent.len() && start.len() == 6 * CELLS * CELLS && n > 0;
        consistent.then_some(Self { points, first, adjacent, start })
    }

    /// The same hull reflected y → −y, vertex numbering and graph kept.
    fn mirrored(&self) -> Self {
        let points = self.points.iter().map(|p| Vector::new(p.x, -p.y, p.z)).collect();
        let start = (0..self.start.len()).map(|c| self.start[mirrored_cell(c)]).collect();
        Self { points, first: self.first.clone(), adjacent: self.adjacent.clone(), start }
    }

    fn climb(&self, dir: Vector) -> usize {
        self.climb_from(dir, None)
    }

    /// The climb from the cube-map start or from `hint` (the last support vertex of a query
    /// nearby), whichever is higher along `dir`.
    fn climb_from(&self, dir: Vector, hint: Option<usize>) -> usize {
        let mut at = self.start[cell_of(dir)] as usize;
        let mut best = self.points[at].dot(dir);
        if let Some(h) = hint.filter(|h| *h < self.points.len()) {
            let d = self.points[h].dot(dir);
            if d > best {
                (at, best) = (h, d);
            }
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
                None => return at,
            }
        }
    }
}

impl SupportMap for ClimbingHull {
    fn local_support_point(&self, dir: Vector) -> Vector {
        self.points[self.climb(dir)]
    }
}

/// A hull climbed from its last support vertex (GJK's successive directions, and the same
/// pair's queries from one IK iterate to the next, move little).
struct WarmClimb<'a> {
    hull: &'a ClimbingHull,
    last: &'a Cell<u32>,
}

impl SupportMap for WarmClimb<'_> {
    fn local_support_point(&self, dir: Vector) -> Vector {
        let v = self.hull.climb_from(dir, Some(self.last.get() as usize));
        self.last.set(v as u32);
        self.hull.points[v]
    }
}

/// GJK's answer: closest points (part a's frame) and the unit normal from a toward b, or a
/// lower bound on the gap (m) with the direction that shows it, or no answer.
enum Gjk {
    Closest { p1: Vector, p2: Vector, normal: Vector },
    Apart { dir: Vector, lower_m: f64 },
    /// The shapes overlap and their depth was not asked for.
    Overlap,
    Failed,
}

/// GJK stops when its upper and lower bounds on the distance are this close (m): far below the
/// 0.1 mm the constraints resolve. parry's own loop runs to a relative 5e-8, which on the
/// G1's finely tessellated hulls takes twice the iterations for digits nothing uses.
const GJK_TOLERANCE_M: f64 = 1e-6;

/// The distance between two convex shapes by GJK on their Minkowski difference A − B (b placed
/// by `pos12` in a's frame), from direction `dir0` (the last normal of the pair). Each step takes
/// v, the simplex point nearest the origin (|v| ≥ distance), and the support s of A − B along
/// d = −v/|v| (−d·s ≤ distance); it stops when the two bounds meet within `GJK_TOLERANCE_M`, when
/// the lower bound passes `max_dist` (apart), or when the simplex holds the origin (overlap:
/// parry's EPA gives the depth). The normal it returns is the direction of the best lower bound,
/// which certifies the gap (the last direction need not: its own bound can be lower).
/// With `warm` (the simplex the pair's last query ended on, as points of A in a's frame and of
/// B in b's), GJK starts from those points placed at this pose: after a small motion they are
/// next to the answer, and a step or two confirms it. `warm` is set to the simplex it ends on.
/// Without `depth`, an overlap ends the query (`Gjk::Overlap`, no EPA).
fn gjk(pos12: &Pose, a: &dyn SupportMap, b: &dyn SupportMap, max_dist: f64, dir0: Option<Vector>, warm: &Cell<WarmSimplex>, depth: bool) -> Gjk {
    let mut simplex = VoronoiSimplex::new();
    let (points, count) = warm.get();
    if count > 0 {
        simplex.reset(CsoPoint::new(points[0].0, pos12 * points[0].1));
        for &(p1, p2) in &points[1..count as usize] {
            simplex.add_point(CsoPoint::new(p1, pos12 * p2));
        }
    } else {
        let dir0 = dir0.or_else(|| pos12.translation.try_normalize()).unwrap_or(Vector::X);
        let s0 = CsoPoint::from_shapes(pos12, a, b, dir0);
        // the shapes' separation along the last query's separating direction bounds the gap
        // from below (−d·s for the support point s of A − B along a unit d): still apart by
        // more than asked, nothing more is needed
        let lower = -dir0.dot(s0.point);
        if lower > max_dist {
            warm.set(([(Vector::ZERO, Vector::ZERO); 3], 0));
            return Gjk::Apart { dir: dir0, lower_m: lower };
        }
        simplex.reset(s0);
    }
    let result = gjk_from(pos12, a, b, max_dist, &mut simplex, count > 0, depth);
    let mut keep = ([(Vector::ZERO, Vector::ZERO); 3], 0u8);
    if matches!(result, Gjk::Closest { .. }) && simplex.dimension() < 3 {
        for i in 0..=simplex.dimension() {
            let p = simplex.point(i);
            keep.0[i] = (p.orig1, pos12.inverse_transform_point(p.orig2));
        }
        keep.1 = simplex.dimension() as u8 + 1;
    }
    warm.set(keep);
    result
}

/// A simplex kept between queries: up to three (point of A in a's frame, point of B in b's).
type WarmSimplex = ([(Vector, Vector); 3], u8);

/// The GJK loop of [`gjk`] from a simplex.
/// `warm`: the simplex holds kept points, so a support point it refuses (collinear or coplanar
/// with it: parry's test) may only mean the kept points are not this pose's; GJK then starts
/// afresh from that support point, once.
fn gjk_from(pos12: &Pose, a: &dyn SupportMap, b: &dyn SupportMap, max_dist: f64, simplex: &mut VoronoiSimplex, mut warm: bool, depth: bool) -> Gjk {
    let mut lower = f64::NEG_INFINITY;
    let mut best_dir = Vector::X;
    let closest = |simplex: &VoronoiSimplex, normal: Vector| {
        let (mut p1, mut p2) = (Vector::ZERO, Vector::ZERO);
        for i in 0..=simplex.dimension() {
            let (c, p) = (simplex.proj_coord(i), simplex.point(i));
            p1 += p.orig1 * c;
            p2 += p.orig2 * c;
        }
        Gjk::Closest { p1, p2, normal }
    };
    for step in 0.. {
        let v = simplex.project_origin_and_reduce();
        let upper = v.length();
        if upper <= 1e-12 || simplex.dimension() == 3 {
            break; // the origin is in the simplex: the shapes overlap
        }
        let dir = -v / upper;
        let s = CsoPoint::from_shapes(pos12, a, b, dir);
        // the best lower bound so far and the direction that shows it: the separation of the
        // shapes along that direction, so it is the normal that certifies the gap
        if -dir.dot(s.point) > lower {
            (lower, best_dir) = (-dir.dot(s.point), dir);
        }
        if lower > max_dist {
            return Gjk::Apart { dir: best_dir, lower_m: lower };
        }
        // converged, no new support point, or out of steps (64: the bounds are then within
        // rounding of each other on any hull here)
        if upper - lower <= GJK_TOLERANCE_M || step == 64 {
            return closest(simplex, best_dir);
        }
        if !simplex.add_point(s) {
            if !warm {
                return closest(simplex, best_dir);
            }
            warm = false;
            simplex.reset(s);
        }
    }
    if !depth {
        return Gjk::Overlap;
    }
    // one EPA per thread, reused: it resets itself per query and keeps its buffers (a new one
    // per penetrating pair was ~5 % of the retarget loop in allocations)
    thread_local! {
        static EPA_SOLVER: std::cell::RefCell<EPA> = std::cell::RefCell::new(EPA::new());
    }
    match EPA_SOLVER.with(|e| e.borrow_mut().closest_points(pos12, a, b, simplex)) {
        Some((p1, p2, normal)) => Gjk::Closest { p1, p2, normal },
        None => Gjk::Failed,
    }
}

/// What one pair's query leaves for its next: GJK's last separating direction (in part a's
/// frame) and each hull's last support vertex.
#[derive(Debug, Default)]
pub struct WarmStart {
    dir: Cell<Option<Vector>>,
    vertex: [Cell<u32>; 2],
    /// The last simplex, and the two parts (addresses) it belongs to: a link pair's query runs
    /// over every pair of their parts, and only the same two parts can reuse it.
    simplex: Cell<WarmSimplex>,
    parts: Cell<(usize, usize)>,
}

/// The convex shapes a link is made of.
#[derive(Clone)]
enum PartShape {
    Hull(ClimbingHull),
    Ball(Ball),
    Cylinder(Cylinder),
}

impl PartShape {
    /// Calls `f` with the shape's support map (a hull climbs from `last`).
    fn with_support<R>(&self, last: &Cell<u32>, f: impl FnOnce(&dyn SupportMap) -> R) -> R {
        match self {
            PartShape::Hull(hull) => f(&WarmClimb { hull, last }),
            PartShape::Ball(b) => f(b),
            PartShape::Cylinder(c) => f(c),
        }
    }
}

fn pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation;
    Pose::from_parts(Vector::new(t.x, t.y, t.z), Rot3::from_xyzw(q.i, q.j, q.k, q.w))
}

/// One convex part of a link: its shape and its pose in the link frame.
#[derive(Clone)]
pub struct HullPart {
    pub link_from_part: Isometry3<f64>,
    shape: PartShape,
    /// Sphere / cylinder data (link frame): (centre a, centre b, radius).
    round: Option<(Vector3<f64>, Vector3<f64>, f64)>,
}

/// What a part query found: the closest approach (within the distance asked), a lower bound on
/// the gap (m) when apart by more, or an overlap whose depth was not asked for.
#[derive(Debug, Clone, Copy)]
pub enum PartQuery {
    Near(PartContact),
    Apart(f64),
    Overlapping,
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
    /// Parts of one link from its collision elements; `symmetric` adds the mirror image (y → −y)
    /// of every element (centre links get a mirror-symmetric bound).
    pub fn from_shapes(shapes: &[CollisionShape], symmetric: bool, link: &str, cache: Option<&HullCache>) -> Result<Vec<HullPart>, RetargetError> {
        let flip = |v: &Vector3<f64>| Vector3::new(v.x, -v.y, v.z);
        let mut out = Vec::new();
        let mut points: Vec<Vector3<f64>> = Vec::new();
        for s in shapes {
            // spheres are cylinders of zero length
            let (a, b, r) = match s {
                CollisionShape::Points(p) => {
                    points.extend(p);
                    continue;
                }
                CollisionShape::Sphere { centre, radius_m } => (*centre, *centre, *radius_m),
                CollisionShape::Cylinder { a, b, radius_m } => (*a, *b, *radius_m),
            };
            out.push(Self::round(a, b, r));
            if symmetric && (a.y.abs() > 1e-9 || b.y.abs() > 1e-9) {
                out.push(Self::round(flip(&a), flip(&b), r));
            }
        }
        if symmetric {
            let mirrored: Vec<Vector3<f64>> = points.iter().map(flip).collect();
            points.extend(mirrored);
        }
        if points.len() >= 4 {
            let pts: Vec<Vector> = points.iter().map(|p| Vector::new(p.x, p.y, p.z)).collect();
            let hull = ClimbingHull::of_points(&pts, cache).ok_or_else(|| RetargetError::Input {
                reason: format!("link '{link}': its collision mesh ({} vertices) has no convex hull; fix: check the mesh file", points.len()),
            })?;
            out.push(HullPart { link_from_part: Isometry3::identity(), shape: PartShape::Hull(hull), round: None });
        }
        Ok(out)
    }

    /// A sphere (a = b) or a cylinder between two end-cap centres (link frame).
    fn round(a: Vector3<f64>, b: Vector3<f64>, r: f64) -> HullPart {
        let axis = b - a;
        if axis.norm() < 1e-9 {
            return HullPart { link_from_part: Isometry3::translation(a.x, a.y, a.z), shape: PartShape::Ball(Ball::new(r)), round: Some((a, a, r)) };
        }
        // parry cylinders run along their local y
        let rot = UnitQuaternion::rotation_between(&Vector3::y(), &axis).unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI));
        HullPart { link_from_part: Isometry3::from_parts(Translation3::from((a + b) / 2.0), rot), shape: PartShape::Cylinder(Cylinder::new(axis.norm() / 2.0, r)), round: Some((a, b, r)) }
    }

    /// A hull part's vertices in the link frame (None for round parts): they bound the mesh as
    /// well as all its vertices do, at a fraction of the count.
    pub fn hull_vertices(&self) -> Option<Vec<Vector3<f64>>> {
        let PartShape::Hull(h) = &self.shape else { return None };
        Some(h.points.iter().map(|p| (self.link_from_part * nalgebra::Point3::new(p.x, p.y, p.z)).coords).collect())
    }

    /// The part reflected y → −y in the link frame (a right link from its left twin).
    pub fn mirrored(&self) -> HullPart {
        let flip = |v: &Vector3<f64>| Vector3::new(v.x, -v.y, v.z);
        match (&self.shape, self.round) {
            (PartShape::Hull(h), _) => HullPart { link_from_part: Isometry3::identity(), shape: PartShape::Hull(h.mirrored()), round: None },
            (_, Some((a, b, r))) => Self::round(flip(&a), flip(&b), r),
            _ => unreachable!("round parts carry their data"),
        }
    }

    /// Closest approach to another part, or, when they are farther apart than `within` (m), a
    /// lower bound on their gap (m; −∞ when GJK gave up).
    /// `warm` holds what the pair's last query found: GJK starts from its separating direction
    /// and the hulls climb from their last support vertices, and it is updated, so a pair
    /// queried iterate after iterate converges in a step or two. (The solver calls
    /// [`query`](Self::query), which can skip an overlap's depth; the tests call this.)
    #[cfg(test)]
    pub fn contact(&self, world_from_link: &Isometry3<f64>, other: &HullPart, world_from_other: &Isometry3<f64>, within: f64, warm: &WarmStart) -> Result<PartContact, f64> {
        match self.query(world_from_link, other, world_from_other, within, warm, true) {
            PartQuery::Near(c) => Ok(c),
            PartQuery::Apart(lower_m) => Err(lower_m),
            PartQuery::Overlapping => unreachable!("the depth was asked for"),
        }
    }

    /// [`contact`](Self::contact), where without `depth` an overlap is only reported as such
    /// (its depth by EPA is most of an overlapping query's cost).
    pub fn query(&self, world_from_link: &Isometry3<f64>, other: &HullPart, world_from_other: &Isometry3<f64>, within: f64, warm: &WarmStart, depth: bool) -> PartQuery {
        let wa = world_from_link * self.link_from_part;
        let wb = world_from_other * other.link_from_part;
        let pos12 = pose(&(wa.inverse() * wb));
        let guess = &warm.dir;
        let parts = (self as *const HullPart as usize, other as *const HullPart as usize);
        if warm.parts.replace(parts) != parts {
            warm.simplex.set(([(Vector::ZERO, Vector::ZERO); 3], 0));
        }
        let result = self.shape.with_support(&warm.vertex[0], |sa| other.shape.with_support(&warm.vertex[1], |sb| gjk(&pos12, sa, sb, within, guess.get(), &warm.simplex, depth)));
        let v = |x: Vector| Vector3::new(x.x, x.y, x.z);
        match result {
            Gjk::Closest { p1, p2, normal } => {
                guess.set(Some(normal));
                // both points are in part a's frame
                let point_a = (wa * nalgebra::Point3::from(v(p1))).coords;
                let point_b = (wa * nalgebra::Point3::from(v(p2))).coords;
                PartQuery::Near(PartContact { point_a, point_b, normal_ab: wa.rotation * v(normal), gap_m: (p2 - p1).dot(normal) })
            }
            Gjk::Apart { dir, lower_m } => {
                guess.set(Some(dir));
                PartQuery::Apart(lower_m)
            }
            Gjk::Overlap => PartQuery::Overlapping,
            Gjk::Failed => PartQuery::Apart(f64::NEG_INFINITY),
        }
    }

    /// Corners of the part's contact patch facing `toward` (a world unit vector): its support
    /// points in `toward` tilted by ±`tilt` along two tangents, in the world (appended to `out`,
    /// duplicates dropped). A flat face touching another body rotates about its edge,
    /// which one witness point does not see; rows on these corners do. Empty for round parts.
    pub fn patch(&self, world_from_link: &Isometry3<f64>, toward: &Vector3<f64>, tilt: f64, out: &mut Vec<Vector3<f64>>) {
        let PartShape::Hull(h) = &self.shape else { return };
        let world_from_part = world_from_link * self.link_from_part;
        let local = world_from_part.rotation.inverse() * toward;
        let helper = if local.z.abs() < 0.9 { Vector3::z() } else { Vector3::x() };
        let u = local.cross(&helper).normalize();
        let v = local.cross(&u);
        let first = out.len();
        for t in [u, -u, v, -v] {
            let d = local + t * tilt;
            let k = h.climb(Vector::new(d.x, d.y, d.z));
            let p = h.points[k];
            let w = (world_from_part * nalgebra::Point3::new(p.x, p.y, p.z)).coords;
            if !out[first..].iter().any(|q| (q - w).norm_squared() < 1e-12) {
                out.push(w);
            }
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
                let PartShape::Hull(h) = &self.shape else { unreachable!("hull parts have no round data") };
                let down = world_from_link.rotation.inverse() * -Vector3::z();
                let p = h.points[h.climb(Vector::new(down.x, down.y, down.z))];
                let low = (world_from_link * nalgebra::Point3::new(p.x as f64, p.y as f64, p.z as f64)).coords;
                (low, low.z)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::{CollisionMeshes, RobotConfig};

    /// Every G1 mesh hull (link frame).
    fn g1_hulls() -> Vec<ClimbingHull> {
        let paths = crate::project::ProjectPaths::discover().unwrap();
        let robot = RobotConfig::load_named(&paths.robots_dir(), "unitree_g1").unwrap();
        let meshes = CollisionMeshes::load(&robot).unwrap();
        let mut out = Vec::new();
        for n in meshes.links_with_collision() {
            for part in HullPart::from_shapes(&meshes.shapes(&n).unwrap(), false, &n, None).unwrap() {
                if let PartShape::Hull(h) = part.shape {
                    out.push(h);
                }
            }
        }
        out
    }

    fn uniform(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    /// The climb from the cube map ends on the vertex an exhaustive scan finds.
    #[test]
    fn hill_climbing_finds_the_support_vertex_of_every_g1_hull() {
        let mut seed = 3;
        for h in g1_hulls() {
            for _ in 0..300 {
                let d = Vector::new(uniform(&mut seed), uniform(&mut seed), uniform(&mut seed));
                let best = h.points.iter().map(|p| p.dot(d)).fold(f64::MIN, f64::max);
                assert!(best - h.points[h.climb(d)].dot(d) < 1e-12);
            }
        }
    }

    /// Hull distances near contact are right to 0.1 mm (5 % of the 2 mm clearance): the
    /// returned normal separates the two vertex sets (an exhaustive scan) by at least the returned
    /// gap − 0.1 mm, which by weak duality bounds the true distance from below; the witness
    /// points are the gap apart; and the warm start (GJK's start direction, the hulls' start
    /// vertices, the simplex of a query nearby) does not move the answer by more than that.
    /// parry's f32 GJK missed by up to 4 cm on these hulls.
    #[test]
    fn hull_distances_are_certified_by_a_separating_direction() {
        const TOL_M: f64 = 1e-4;
        let hulls = g1_hulls();
        let part = |h: &ClimbingHull| HullPart { link_from_part: Isometry3::identity(), shape: PartShape::Hull(h.clone()), round: None };
        let mut seed = 11;
        // (queries that started from a kept simplex, queries that tried)
        let mut simplex_starts = (0usize, 0usize);
        for case in 0..600 {
            let (ha, hb) = (&hulls[case % hulls.len()], &hulls[(case * 7 + 3) % hulls.len()]);
            let (a, b) = (part(ha), part(hb));
            let rot = UnitQuaternion::from_scaled_axis(Vector3::new(uniform(&mut seed), uniform(&mut seed), uniform(&mut seed)) * 3.0);
            let dir = Vector3::new(uniform(&mut seed), uniform(&mut seed), uniform(&mut seed)).normalize();
            let ta = Isometry3::identity();
            // b's centroid on a's, then b slides along dir until the hulls are a few millimetres apart
            let centroid = |h: &ClimbingHull| h.points.iter().fold(Vector3::zeros(), |s, p| s + Vector3::new(p.x, p.y, p.z)) / h.points.len() as f64;
            let (ca, cb) = (centroid(ha), centroid(hb));
            let at = |t: f64| Isometry3::from_parts(Translation3::from(ca + dir * t), rot) * Isometry3::translation(-cb.x, -cb.y, -cb.z);
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..40 {
                let mid = (lo + hi) / 2.0;
                if a.contact(&ta, &b, &at(mid), 1.0, &WarmStart::default()).is_ok_and(|c| c.gap_m < 0.0) { lo = mid } else { hi = mid }
            }
            let tb = at(hi + 0.005 * (1.0 + uniform(&mut seed)));
            let world_b: Vec<Vector3<f64>> = hb.points.iter().map(|p| (tb * nalgebra::Point3::new(p.x, p.y, p.z)).coords).collect();
            let separation = |n: &Vector3<f64>| {
                let top_a = ha.points.iter().map(|p| n.dot(&Vector3::new(p.x, p.y, p.z))).fold(f64::MIN, f64::max);
                world_b.iter().map(|p| n.dot(p)).fold(f64::MAX, f64::min) - top_a
            };
            let cold = a.contact(&ta, &b, &tb, 0.05, &WarmStart::default()).expect("within 1 cm");
            assert!(cold.gap_m > 0.0);
            for k in 0..6 {
                let start = Vector::new(uniform(&mut seed), uniform(&mut seed), uniform(&mut seed)).normalize();
                // warm: a random direction and start vertices, and (k ≥ 3) the simplex a query at
                // a pose up to 3 mm and 0.02 rad away ended on
                let warm = WarmStart { dir: Cell::new(Some(start)), vertex: [Cell::new(case as u32 % 7), Cell::new(k as u32)], ..Default::default() };
                if k >= 3 {
                    let nudge = Isometry3::from_parts(Translation3::new(0.003 * uniform(&mut seed), 0.003 * uniform(&mut seed), 0.003 * uniform(&mut seed)), UnitQuaternion::from_scaled_axis(Vector3::new(uniform(&mut seed), uniform(&mut seed), uniform(&mut seed)) * 0.012));
                    let _ = a.contact(&ta, &b, &(nudge * tb), 0.05, &warm);
                    simplex_starts.1 += 1;
                    simplex_starts.0 += (warm.simplex.get().1 > 0) as usize;
                }
                let c = if k == 0 { cold } else { a.contact(&ta, &b, &tb, 0.05, &warm).expect("same pose") };
                assert!(c.gap_m - separation(&c.normal_ab) < TOL_M, "case {case}: gap {} but the normal separates by {}", c.gap_m, separation(&c.normal_ab));
                assert!(((c.point_b - c.point_a).norm() - c.gap_m).abs() < TOL_M);
                assert!((c.gap_m - cold.gap_m).abs() < TOL_M, "case {case}: the warm start moved the gap: {} vs {}", c.gap_m, cold.gap_m);
            }
        }
        // most nudged queries stay apart and leave their simplex, so the warm path is tested
        assert!(simplex_starts.0 * 10 > simplex_starts.1 * 8, "{simplex_starts:?}");
    }

    /// A hull read back from the cache is the hull built from the vertices; a truncated or
    /// foreign cache file is ignored and the hull rebuilt.
    #[test]
    fn cached_hulls_equal_built_ones_and_bad_cache_files_are_rebuilt() {
        let paths = crate::project::ProjectPaths::discover().unwrap();
        let robot = RobotConfig::load_named(&paths.robots_dir(), "unitree_g1").unwrap();
        let meshes = CollisionMeshes::load(&robot).unwrap();
        let CollisionShape::Points(verts) = meshes.shapes("torso_link").unwrap().remove(0) else { panic!("torso_link is a mesh") };
        let pts: Vec<Vector> = verts.iter().map(|p| Vector::new(p.x, p.y, p.z)).collect();
        let dir = tempfile::tempdir().unwrap();
        let cache = HullCache::at(dir.path().to_path_buf());
        let built = ClimbingHull::of_points(&pts, None).unwrap();
        let same = |h: &ClimbingHull| h.points == built.points && h.first == built.first && h.adjacent == built.adjacent && h.start == built.start;
        let first = ClimbingHull::of_points(&pts, Some(&cache)).unwrap();
        let files: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().path()).collect();
        assert_eq!(files.len(), 1, "one cache file per hull");
        assert!(same(&first));
        assert!(same(&ClimbingHull::of_points(&pts, Some(&cache)).unwrap()), "read back from the cache");
        let bytes = std::fs::read(&files[0]).unwrap();
        std::fs::write(&files[0], &bytes[..bytes.len() / 2]).unwrap();
        assert!(ClimbingHull::from_bytes(&std::fs::read(&files[0]).unwrap(), pts.len()).is_none());
        assert!(same(&ClimbingHull::of_points(&pts, Some(&cache)).unwrap()), "a truncated file is rebuilt");
        assert!(ClimbingHull::from_bytes(&bytes, pts.len() + 1).is_none(), "another vertex count is refused");
    }
}
