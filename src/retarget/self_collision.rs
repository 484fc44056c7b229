//! Self-collision and floor constraints for the IK, on the links' convex hulls.
//!
//! Every pair of links with collision geometry keeps a clearance between their hulls
//! (`link_hull.rs`): `margin_m`, or half their gap in the zero pose when that is smaller (the
//! G1's shoulder and torso hulls are 8 mm apart at rest). Skipped: parent–child pairs (MuJoCo's
//! rule), pairs already overlapping in the zero pose (neighbours, which no motion separates; the
//! validator's rule), and pairs moved by ≤ 3 joints that never overlap deeper than
//! `tolerated_overlap_m` over a sweep of those joints' ranges. Every link outside the feet's
//! subtrees keeps its lowest point `margin_m` above z = 0.
//! Bounding capsules of each link (`collision_proxy.rs`) and a bounding sphere are the broad
//! phases that skip the hull query for pairs that are far apart.
//!
//! Linearisation, per pair within clearance + `band_m` (closest points p on A, q on B, unit
//! n from A toward B): gap(x + Δ) ≈ gap + nᵀ(J_B(q) − J_A(p))Δ ≥ clearance, i.e. the step row
//! a = nᵀ(J_B(q) − J_A(p)) with a·Δ ≥ clearance − gap, plus the same row for each corner v of
//! A's contact patch against B's support plane (gap_v = n·(q − v)) and of B's against A's; for
//! the floor, a = e_zᵀ J(p_low). The last linearisation is kept: `violation_near` judges a pair
//! that has moved < `LINEAR_TRUST_M` since by its rows and every other pair by hull queries,
//! and `stale` says when a pair may have moved near its clearance (time to linearise again).
//! The linearisation's pass also keeps a lower bound on every prepared pair's gap
//! (`GapReference`): the queries after it skip a pair while that bound, less how far each of
//! its two links has moved since, still clears their threshold.

use std::cell::Cell;

use nalgebra::{DVector, Isometry3, Point3, Vector3};

use super::collision_proxy::{LinkCapsule, closest_points};
use super::link_hull::{HullPart, PartContact, PartQuery, WarmStart};
use super::ik_solver::{IkState, StepConstraints};
use super::step_rows::StepRows;
use super::RetargetError;
use crate::robot::{CollisionMeshes, CollisionShape, LinkId, RobotModel};

/// One link's geometry: hull parts, capsule index range, and a bounding sphere (link frame).
struct LinkGeom {
    link: LinkId,
    name: String,
    parts: Vec<HullPart>,
    capsules: std::ops::Range<usize>,
    centre: Vector3<f64>,
    radius_m: f64,
    /// Largest distance of the geometry from the link origin (m).
    reach_m: f64,
}

struct LinkPair {
    a: usize,
    b: usize,
    /// The two bounding spheres' radii summed (m; the broad phases' first term).
    radii_m: f64,
    /// Clearance kept between the two links (m).
    clearance_m: f64,
    /// What the pair's last hull query found (a warm start for the next).
    warm: WarmStart,
    /// A lower bound on the gap at the last hull query and b's pose in a's frame then: while b
    /// has moved by δ ≤ |Δt| + 2 sin(θ/2)·reach_b since, the gap is still ≥ bound − δ (no query needed).
    last: Cell<Option<(f64, Isometry3<f64>)>>,
}

/// The closest approach of two links (or a link and the floor, `link_b` = "floor") at some pose.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ProxyGap {
    pub link_a: String,
    pub link_b: String,
    /// Hull distance (m; negative = penetration depth).
    pub gap_m: f64,
}

/// The robot's collision geometry, the pairs that are checked and the floor links.
pub struct SelfCollisionModel {
    links: Vec<LinkGeom>,
    capsules: Vec<LinkCapsule>,
    pairs: Vec<LinkPair>,
    floor: Vec<usize>,
    /// The foot links (geometry index) by side (0 left, 1 right): floor links only while that
    /// foot is off its plant (`set_swing_clearance`), at its clearance (a planted sole sits at 0).
    feet: Vec<(usize, usize)>,
    swing_clearance_m: Cell<[f64; 2]>,
    /// Clearance kept between hulls and above the floor (m).
    margin_m: f64,
    /// Pairs closer than clearance + band are linearised into constraints (m): the step then
    /// cannot jump through a pair that is still apart.
    band_m: f64,
    /// When set (by `prepare`), the pairs the queries look at.
    prepared: std::cell::RefCell<Option<Prepared>>,
    /// The rows of the last `linearise`, for `violation_near`.
    linearisation: std::cell::RefCell<Linearisation>,
    /// Gap bounds at the last `linearise` (fresh for the pairs it queried, carried less their
    /// motion for those the last bounds still cleared), for the queries after it.
    reference: std::cell::RefCell<Option<GapReference>>,
}

/// Lower bounds on the prepared pairs' gaps at one pose (the last linearisation), with each
/// link's pose then: while link a has moved by δ_a and b by δ_b since (`moved_by`, in the world),
/// the pair's gap is still ≥ bound − δ_a − δ_b, so a query whose threshold that clears skips it
/// without its sphere, motion or capsule tests.
struct GapReference {
    /// World pose of each geometry's link.
    poses: Vec<Isometry3<f64>>,
    /// Per pair (m; −∞ for a pair not visited).
    lower_m: Vec<f64>,
}

/// Relative motion below which a linearised pair is judged by its rows instead of a hull query
/// (m): half the default 1 cm band; the rows' error is second order in it.
const LINEAR_TRUST_M: f64 = 0.005;

/// How far any point within `reach_m` of a body's origin has moved between two of its poses
/// (m): |t₁ − t₀| + ‖R₁ − R₀‖·reach, with ‖R₁ − R₀‖ = 2 sin(θ/2) = 2|imag(q₁q₀⁻¹)| for the
/// rotation θ between them (no trigonometry).
fn moved_by(now: &Isometry3<f64>, then: &Isometry3<f64>, reach_m: f64) -> f64 {
    (now.translation.vector - then.translation.vector).norm() + 2.0 * (now.rotation * then.rotation.inverse()).imag().norm() * reach_m
}

/// One pair's (or floor link's) rows from the last linearisation, with its pose then.
struct Record {
    pair: Option<usize>,
    /// Geometry index of link a (the floor link for a floor record).
    a: usize,
    /// Its rows in the last linearisation's `StepRows` (contiguous: a pair's, or a floor link's
    /// parts', are written one after another).
    rows: std::ops::Range<usize>,
    /// b in a's frame (a pair) or the link in the world (floor), at the linearisation.
    pose_then: Isometry3<f64>,
    /// Reach of b's geometry (of the floor link's) from its origin (m).
    reach_m: f64,
    /// Gap minus clearance at the linearisation (m; the smallest of its contacts).
    slack_m: f64,
}

/// The last linearisation, indexed by pair and by floor link.
#[derive(Default)]
struct Linearisation {
    records: Vec<Record>,
    pair_record: Vec<Option<usize>>,
    floor_record: Vec<Option<usize>>,
}

/// The pairs `prepare` chose, with the bounding-sphere centres and the reach (m) it chose them at.
struct Prepared {
    pairs: Vec<usize>,
    centres: Vec<Point3<f64>>,
    reach_m: f64,
}

/// Whether two bounding spheres (centres, radii summed with a margin: `reach`) are nearer than
/// that reach: |c_a − c_b| < reach, compared squared (no square root).
fn spheres_within(a: &Point3<f64>, b: &Point3<f64>, reach: f64) -> bool {
    reach > 0.0 && (a - b).norm_squared() < reach * reach
}

/// World positions at one pose: each link's bounding-sphere centre, and each capsule's segment
/// once a query needs it (most pairs and floor links stop at the spheres or the motion bound).
struct WorldProxies<'p> {
    poses: &'p [Isometry3<f64>],
    centres: Vec<Point3<f64>>,
    ends: Vec<Option<(Vector3<f64>, Vector3<f64>)>>,
}

impl WorldProxies<'_> {
    fn ends(&mut self, capsules: &[LinkCapsule], c: usize) -> (Vector3<f64>, Vector3<f64>) {
        *self.ends[c].get_or_insert_with(|| capsules[c].world(self.poses))
    }
}

/// What one pass over every pair found (`SelfCollisionModel::summary`).
#[derive(Debug, Clone)]
pub struct CollisionSummary {
    pub violation_m: f64,
    pub deepest: Option<ProxyGap>,
    pub active: Vec<(String, String)>,
}

/// What `near` reports: a link pair (or floor link, b == a) with its contact.
struct Near {
    /// The pair's index (None for the floor).
    pair: Option<usize>,
    a: usize,
    b: usize,
    contact: PartContact,
    clearance_m: f64,
}

impl SelfCollisionModel {
    /// Geometry for every link with collision elements (right-side links are the left ones
    /// mirrored: the G1 is left–right symmetric and mirrored geometry keeps the retarget exactly
    /// mirror-symmetric; centre links get a mirror-symmetric bound), the checked pairs with their
    /// clearances, and the floor links.
    /// `foot_links` are [left, right]; a foot off its plant keeps its clearance above the floor
    /// (`set_swing_clearance`).
    #[allow(clippy::too_many_arguments)]
    pub fn build(model: &RobotModel, meshes: &CollisionMeshes, foot_links: &[String], slices: usize, margin_m: f64, band_m: f64, tolerated_overlap_m: f64, self_collision: bool) -> Result<Self, RetargetError> {
        let with_geometry: Vec<String> = meshes.links_with_collision().into_iter().filter(|n| model.link_id(n).is_ok()).collect();
        let twin = |n: &str| -> Option<String> {
            let t = if let Some(r) = n.strip_prefix("left_") { format!("right_{r}") } else { format!("left_{}", n.strip_prefix("right_")?) };
            model.link_id(&t).is_ok().then_some(t)
        };
        // a side link without geometry whose twin has some gets the twin's, mirrored (the G1's
        // URDF misspells left_pinky_link's <collision>, which MuJoCo's MJCF has)
        let mut names = with_geometry.clone();
        for n in &with_geometry {
            if let Some(t) = twin(n).filter(|t| !names.contains(t)) {
                names.push(t);
            }
        }
        let cache = super::hull_cache::HullCache::from_env();
        // own geometry first, then the mirrored twins (exact reflections, vertex numbering kept)
        let mut built: std::collections::BTreeMap<String, (Vec<LinkCapsule>, Vec<HullPart>)> = Default::default();
        let sources: Vec<(String, Option<String>)> = names
            .iter()
            .map(|name| {
                // right links come from the left twin when it has geometry, left links from the
                // right twin only when they have none
                let source = twin(name).filter(|t| with_geometry.contains(t) && (name.starts_with("right_") || !with_geometry.contains(name)));
                (name.clone(), source)
            })
            .collect();
        for (name, source) in &sources {
            if source.is_none() {
                let centre_link = !name.starts_with("left_") && !name.starts_with("right_");
                let shapes = meshes.shapes(name)?;
                let parts = HullPart::from_shapes(&shapes, centre_link, name, cache.as_ref())?;
                // capsules around the hulls' vertices (convex bounds of the hull bound the mesh)
                let bounded: Vec<CollisionShape> = shapes.into_iter().filter(|s| !matches!(s, CollisionShape::Points(_))).chain(parts.iter().filter_map(HullPart::hull_vertices).map(CollisionShape::Points)).collect();
                built.insert(name.clone(), (LinkCapsule::fit(model.link_id(name)?, name, &bounded, slices, centre_link), parts));
            }
        }
        for (name, source) in &sources {
            if let Some(src) = source {
                let link = model.link_id(name)?;
                let (caps, parts) = built.get(src).expect("sources are built first");
                let mirrored = (caps.iter().map(|c| c.mirrored_onto(link, name)).collect(), parts.iter().map(HullPart::mirrored).collect());
                built.insert(name.clone(), mirrored);
            }
        }
        let mut capsules = Vec::new();
        let mut links = Vec::new();
        for name in &names {
            let link = model.link_id(name)?;
            let (fitted, parts) = built.remove(name).expect("every name is built");
            if fitted.is_empty() || parts.is_empty() {
                continue;
            }
            let ends: Vec<Vector3<f64>> = fitted.iter().flat_map(|c| [c.a, c.b]).collect();
            let centre = ends.iter().sum::<Vector3<f64>>() / ends.len() as f64;
            let reach_m = fitted.iter().map(|c| c.a.norm().max(c.b.norm()) + c.radius_m).fold(0.0, f64::max);
            let radius_m = fitted.iter().map(|c| (c.a - centre).norm().max((c.b - centre).norm()) + c.radius_m).fold(0.0, f64::max);
            links.push(LinkGeom { link, name: name.clone(), parts, capsules: capsules.len()..capsules.len() + fitted.len(), centre, radius_m, reach_m });
            capsules.extend(fitted);
        }
        // every link outside the feet's subtrees stays above the floor (the feet have their own
        // sole targets and the final lift)
        let foot_ids: Vec<LinkId> = foot_links.iter().map(|n| model.link_id(n)).collect::<Result<_, _>>()?;
        let in_foot = |mut l: LinkId| loop {
            if foot_ids.contains(&l) {
                break true;
            }
            match model.links[l].parent {
                Some(p) => l = p,
                None => break false,
            }
        };
        let floor: Vec<usize> = (0..links.len()).filter(|&k| !in_foot(links[k].link)).collect();
        let feet: Vec<(usize, usize)> = foot_ids.iter().enumerate().filter_map(|(side, id)| links.iter().position(|g| g.link == *id).map(|k| (k, side))).collect();
        let mut me = Self {
            links,
            capsules,
            pairs: Vec::new(),
            floor,
            feet,
            swing_clearance_m: Cell::new([0.0; 2]),
            margin_m,
            band_m,
            prepared: Default::default(),
            linearisation: Default::default(),
            reference: Default::default(),
        };
        // clearances from the zero pose
        let zero = model.forward_kinematics(&Isometry3::translation(0.0, 0.0, 1.0), &vec![0.0; model.dof()])?;
        for i in 0..if self_collision { me.links.len() } else { 0 } {
            for j in i + 1..me.links.len() {
                let (li, lj) = (me.links[i].link, me.links[j].link);
                if model.links[li].parent == Some(lj) || model.links[lj].parent == Some(li) {
                    continue;
                }
                let warm = WarmStart::default();
                let clearance_m = match me.hull_contact(i, j, &zero, 2.0 * margin_m, &warm, true).0.map(|c| c.gap_m) {
                    Some(g) if g <= 0.0 => continue,
                    Some(g) => margin_m.min(g / 2.0),
                    None => margin_m,
                };
                // links moved relative to each other by at most 3 joints: sweep those joints over
                // their range; a pair whose deepest overlap on the whole grid is shallower than
                // `tolerated_overlap_m` is left free (overlapping hulls of neighbouring links are
                // mesh artefacts; the validator does not count contacts that shallow)
                let path = model.joints_between(li, lj);
                if path.len() <= 3 {
                    let steps: usize = [1, 33, 17, 7][path.len()];
                    let mut q = vec![0.0; model.dof()];
                    let mut closest = f64::INFINITY;
                    let mut poses = zero.clone();
                    for k in 0..steps.pow(path.len() as u32) {
                        let mut rest_k = k;
                        for &jt in &path {
                            let lim = &model.joints[jt].limits;
                            q[jt] = lim.lower_rad + (lim.upper_rad - lim.lower_rad) * (rest_k % steps) as f64 / (steps - 1) as f64;
                            rest_k /= steps;
                        }
                        model.forward_kinematics_into(&Isometry3::translation(0.0, 0.0, 1.0), &q, &mut poses)?;
                        if let Some(c) = me.hull_contact(i, j, &poses, 2.0 * margin_m, &warm, true).0 {
                            closest = closest.min(c.gap_m);
                        }
                    }
                    if closest > -tolerated_overlap_m {
                        continue;
                    }
                }
                // a left–right pair is ordered by its side-free names, so the mirror image of the
                // pair (A, B) is (mirror A, mirror B) and GJK sees mirrored inputs in the same roles
                let bare = |n: &str| n.trim_start_matches("left_").trim_start_matches("right_").to_string();
                let (ni, nj) = (&me.links[i].name, &me.links[j].name);
                let opposite = (ni.starts_with("left_") && nj.starts_with("right_")) || (ni.starts_with("right_") && nj.starts_with("left_"));
                let (a, b) = if opposite && bare(nj) < bare(ni) { (j, i) } else { (i, j) };
                let radii_m = me.links[a].radius_m + me.links[b].radius_m;
                me.pairs.push(LinkPair { a, b, radii_m, clearance_m, warm: WarmStart::default(), last: Cell::new(None) });
            }
        }
        Ok(me)
    }

    /// World positions of the links' bounding-sphere centres.
    fn centres(&self, poses: &[Isometry3<f64>]) -> Vec<Point3<f64>> {
        self.links.iter().map(|g| poses[g.link] * Point3::from(g.centre)).collect()
    }

    /// World positions of the links' bounding-sphere centres (the capsules' segments on demand).
    fn world<'p>(&self, poses: &'p [Isometry3<f64>]) -> WorldProxies<'p> {
        WorldProxies { poses, centres: self.centres(poses), ends: vec![None; self.capsules.len()] }
    }

    /// Restricts the following queries to the pairs whose bounding spheres are within `reach_m`
    /// of each other (plus their clearance) at these poses: one solve moves no link farther.
    pub fn prepare(&self, poses: &[Isometry3<f64>], reach_m: f64) {
        let centres = self.centres(poses);
        // every index is written and the length advances only for the pairs kept (no branch
        // on a test whose outcome is close to random from pair to pair)
        let mut pairs = vec![0usize; self.pairs.len()];
        let mut kept = 0;
        for (k, p) in self.pairs.iter().enumerate() {
            pairs[kept] = k;
            kept += usize::from(spheres_within(&centres[p.a], &centres[p.b], p.radii_m + p.clearance_m + self.band_m + reach_m));
        }
        pairs.truncate(kept);
        *self.prepared.borrow_mut() = Some(Prepared { pairs, centres, reach_m });
    }

    /// Whether the prepared pairs still hold every pair that can be within its clearance +
    /// `extra` at these poses: a pair left out had its bounding spheres ≥ clearance + band +
    /// reach apart, so it qualifies only if its two centres have moved ≥ band + reach − extra
    /// together since.
    pub fn prepared_covers(&self, poses: &[Isometry3<f64>], extra: f64) -> bool {
        let prepared = self.prepared.borrow();
        let Some(p) = prepared.as_ref() else { return true };
        let moved = self.centres(poses).iter().zip(&p.centres).map(|(now, then)| (now - then).norm()).fold(0.0, f64::max);
        2.0 * moved < self.band_m + p.reach_m - extra
    }

    /// Back to checking every pair.
    pub fn release(&self) {
        *self.prepared.borrow_mut() = None;
    }

    /// How high above the floor each foot's sole must stay in the frame the next queries are
    /// about ([left, right], m; 0: the foot is free to touch it, as a planted one).
    pub fn set_swing_clearance(&self, clearance_m: [f64; 2]) {
        self.swing_clearance_m.set(clearance_m);
    }

    /// How far the feet off their plants are below their clearance at a pose (m; ≤ 0: none is).
    pub fn swing_shortfall(&self, poses: &[Isometry3<f64>]) -> f64 {
        let clearance = self.swing_clearance_m.get();
        let mut worst = f64::NEG_INFINITY;
        for &(k, side) in self.feet.iter().filter(|(_, side)| clearance[*side] > 0.0) {
            let g = &self.links[k];
            for part in &g.parts {
                worst = worst.max(clearance[side] - part.lowest(&poses[g.link]).1);
            }
        }
        worst
    }

    /// Number of checked link pairs.
    pub fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    /// The closest contact of two links' hull parts, if any is nearer than `within` (no broad phase).
    /// With it, a lower bound on the gap (m): the contact's gap, or the parts' separations.
    /// Without `depth`, two parts found overlapping end the query unmeasured: the contact then
    /// reads gap 0 at link a's origin (its violation is at least the clearance) and the bound −∞.
    fn hull_contact(&self, i: usize, j: usize, poses: &[Isometry3<f64>], within: f64, warm: &WarmStart, depth: bool) -> (Option<PartContact>, f64) {
        let (ga, gb) = (&self.links[i], &self.links[j]);
        let (ta, tb) = (&poses[ga.link], &poses[gb.link]);
        let mut best: Option<PartContact> = None;
        let mut bound = f64::INFINITY;
        for pa in &ga.parts {
            for pb in &gb.parts {
                match pa.query(ta, pb, tb, within, warm, depth) {
                    PartQuery::Near(c) => {
                        bound = bound.min(c.gap_m);
                        if c.gap_m < within && best.is_none_or(|b| c.gap_m < b.gap_m) {
                            best = Some(c);
                        }
                    }
                    PartQuery::Apart(apart) => bound = bound.min(apart),
                    PartQuery::Overlapping => {
                        let at = ta.translation.vector;
                        return (Some(PartContact { point_a: at, point_b: at, normal_ab: Vector3::z(), gap_m: 0.0 }), f64::NEG_INFINITY);
                    }
                }
            }
        }
        (best, bound)
    }

    /// A checked pair's closest contact, if nearer than `within`, once its bounding spheres are
    /// (the caller tests them, inline: most pairs stop there): the motion bound since the last
    /// query, the capsules, then the hulls.
    /// With it, a lower bound on the pair's gap at these poses (m).
    /// `depth`: as in [`hull_contact`](Self::hull_contact).
    fn pair_contact(&self, pair: &LinkPair, poses: &[Isometry3<f64>], w: &mut WorldProxies, within: f64, depth: bool) -> (Option<PartContact>, f64) {
        let (i, j) = (pair.a, pair.b);
        let (ga, gb) = (&self.links[i], &self.links[j]);
        let a_from_b = poses[ga.link].inverse() * poses[gb.link];
        if let Some((bound, then)) = pair.last.get() {
            let moved = moved_by(&a_from_b, &then, gb.reach_m);
            if bound - moved >= within {
                return (None, bound - moved);
            }
        }
        // the capsules contain the hulls, so their gap bounds the hulls' from below; a pair they
        // show apart keeps that bound for the motion test of the next queries
        let mut caps_gap = f64::INFINITY;
        for x in ga.capsules.clone() {
            for y in gb.capsules.clone() {
                let ((a0, a1), (b0, b1)) = (w.ends(&self.capsules, x), w.ends(&self.capsules, y));
                let (p, q) = closest_points(&a0, &a1, &b0, &b1);
                caps_gap = caps_gap.min((p - q).norm() - self.capsules[x].radius_m - self.capsules[y].radius_m);
            }
        }
        if caps_gap >= within {
            pair.last.set(Some((caps_gap, a_from_b)));
            return (None, caps_gap);
        }
        let (best, bound) = self.hull_contact(i, j, poses, within, &pair.warm, depth);
        pair.last.set(Some((bound, a_from_b)));
        (best, bound)
    }

    /// Calls `f` for every checked pair closer than its clearance + `extra`, and every floor link
    /// lower than margin + `extra`.
    fn near(&self, poses: &[Isometry3<f64>], extra: f64, f: impl FnMut(Near)) {
        self.near_where(poses, extra, |_| true, |_| true, f)
    }

    /// [`near`](Self::near), keeping each visited pair's gap bound as the reference for the
    /// queries after it (`GapReference`).
    fn near_as_reference(&self, poses: &[Isometry3<f64>], extra: f64, f: impl FnMut(Near)) {
        let mut lower_m = vec![f64::NEG_INFINITY; self.pairs.len()];
        self.visit_near(poses, extra, |_| true, |_| true, f, Some(&mut lower_m), None);
        let poses = self.links.iter().map(|g| poses[g.link]).collect();
        *self.reference.borrow_mut() = Some(GapReference { poses, lower_m });
    }

    /// [`near`](Self::near) over the pairs (by index) and floor links (by geometry index) that
    /// `pair_wanted` and `floor_wanted` accept.
    fn near_where(&self, poses: &[Isometry3<f64>], extra: f64, pair_wanted: impl FnMut(usize) -> bool, floor_wanted: impl FnMut(usize) -> bool, f: impl FnMut(Near)) {
        self.visit_near(poses, extra, pair_wanted, floor_wanted, f, None, None)
    }

    /// [`near_where`](Self::near_where); with `record`, each visited pair's gap bound at these
    /// poses is written there (for a pair the reference skips: its bound less the motion).
    /// With `budget` (what the caller's sum may still grow by before it stops caring, which `f`
    /// lowers), the visit ends once it is spent, and an overlap of a pair whose clearance alone
    /// spends it is reported unmeasured (gap 0: `hull_contact`).
    #[allow(clippy::too_many_arguments)]
    fn visit_near(&self, poses: &[Isometry3<f64>], extra: f64, mut pair_wanted: impl FnMut(usize) -> bool, mut floor_wanted: impl FnMut(usize) -> bool, mut f: impl FnMut(Near), mut record: Option<&mut Vec<f64>>, budget: Option<&Cell<f64>>) {
        let spent = || budget.is_some_and(|b| b.get() <= 0.0);
        let mut w = self.world(poses);
        let reference = self.reference.borrow();
        // each link's motion since the reference (m)
        let moved: Option<(Vec<f64>, &[f64])> = reference.as_ref().map(|r| {
            let moved = self.links.iter().zip(&r.poses).map(|(g, then)| moved_by(&poses[g.link], then, g.reach_m)).collect();
            (moved, r.lower_m.as_slice())
        });
        let mut visit = |k: usize| {
            let pair = &self.pairs[k];
            if !pair_wanted(k) || spent() {
                return;
            }
            let within = pair.clearance_m + extra;
            if let Some((moved, lower)) = &moved {
                let bound = lower[k] - moved[pair.a] - moved[pair.b];
                if bound >= within {
                    if let Some(r) = record.as_deref_mut() {
                        r[k] = bound;
                    }
                    return;
                }
            }
            if !spheres_within(&w.centres[pair.a], &w.centres[pair.b], pair.radii_m + within) {
                if let Some(r) = record.as_deref_mut() {
                    r[k] = (w.centres[pair.a] - w.centres[pair.b]).norm() - pair.radii_m;
                }
                return;
            }
            let depth = budget.is_none_or(|b| pair.clearance_m < b.get());
            let (contact, bound) = self.pair_contact(pair, poses, &mut w, within, depth);
            if let Some(r) = record.as_deref_mut() {
                r[k] = bound;
            }
            if let Some(contact) = contact {
                f(Near { pair: Some(k), a: pair.a, b: pair.b, contact, clearance_m: pair.clearance_m });
            }
        };
        match self.prepared.borrow().as_ref() {
            Some(p) => p.pairs.iter().for_each(|&k| visit(k)),
            None => (0..self.pairs.len()).for_each(visit),
        }
        let swing = self.swing_clearance_m.get();
        let swinging = self.feet.iter().filter(|(_, side)| swing[*side] > 0.0).map(|(k, side)| (*k, swing[*side]));
        for (l, clearance) in self.floor.iter().map(|&l| (l, self.margin_m)).chain(swinging) {
            if !floor_wanted(l) || spent() {
                continue;
            }
            let g = &self.links[l];
            // the bounding sphere contains the capsules, and they the hulls: skip the hull scan
            // when the sphere, or else every capsule, is high enough
            if w.centres[l].z - g.radius_m >= clearance + extra {
                continue;
            }
            let low_capsule = g.capsules.clone().map(|c| {
                let (a0, a1) = w.ends(&self.capsules, c);
                a0.z.min(a1.z) - self.capsules[c].radius_m
            });
            if low_capsule.fold(f64::INFINITY, f64::min) >= clearance + extra {
                continue;
            }
            for part in &g.parts {
                let (low, height) = part.lowest(&poses[g.link]);
                if height < clearance + extra {
                    let on_floor = Vector3::new(low.x, low.y, 0.0);
                    f(Near { pair: None, a: l, b: l, contact: PartContact { point_a: low, point_b: on_floor, normal_ab: -Vector3::z(), gap_m: height }, clearance_m: clearance });
                }
            }
        }
    }

    /// How far a linearised pair (or floor link) has moved since its linearisation (m): b's
    /// translation in a's frame + the chord of its rotation × b's reach (a floor link: in the world).
    fn moved_since(&self, rec: &Record, poses: &[Isometry3<f64>]) -> f64 {
        let now = match rec.pair {
            Some(k) => {
                let p = &self.pairs[k];
                poses[self.links[p.a].link].inverse() * poses[self.links[p.b].link]
            }
            None => poses[self.links[rec.a].link],
        };
        moved_by(&now, &rec.pose_then, rec.reach_m)
    }

    /// The largest clearance − gap over the pairs and floor links closer than their clearance
    /// + `within_m` at a pose (m; −∞ when none is): > 0 is the worst violation, > −`within_m`
    /// says some constraint is within `within_m` of binding.
    pub fn worst_violation(&self, poses: &[Isometry3<f64>], within_m: f64) -> f64 {
        let mut worst = f64::NEG_INFINITY;
        self.near(poses, within_m.max(0.0), |n| worst = worst.max(n.clearance_m - n.contact.gap_m));
        worst
    }

    /// One pass over every pair at a pose: the total violation, the deepest overlap (gap < 0),
    /// and the constraints at or inside their clearance + `active_tol` (link names).
    pub fn summary(&self, poses: &[Isometry3<f64>], active_tol: f64) -> CollisionSummary {
        let mut out = CollisionSummary { violation_m: 0.0, deepest: None, active: Vec::new() };
        self.near(poses, active_tol.max(0.0), |n| {
            let name_b = if n.a == n.b { "floor".to_string() } else { self.links[n.b].name.clone() };
            let gap = n.contact.gap_m;
            out.violation_m += (n.clearance_m - gap).max(0.0);
            if gap < 0.0 && out.deepest.as_ref().is_none_or(|d| gap < d.gap_m) {
                out.deepest = Some(ProxyGap { link_a: self.links[n.a].name.clone(), link_b: name_b.clone(), gap_m: gap });
            }
            if gap <= n.clearance_m + active_tol {
                out.active.push((self.links[n.a].name.clone(), name_b));
            }
        });
        out
    }
}
/// The tilt of the patch-corner directions (tan ≈ 27°): corners of a face within that angle of
/// the contact normal.
const PATCH_TILT: f64 = 0.5;

/// A link's spatial Jacobian at its origin, whose rows give any of its points' rows cheaply:
/// n·v(p) = n·v(o) + ((p − o) × n)·ω.
/// Only its non-zero columns are kept (the root's six and the link's chain, ≤ 16 of 35).
struct LinkJacobian {
    origin: Vector3<f64>,
    /// (column, linear velocity of the origin, angular velocity) per non-zero column.
    columns: Vec<(usize, Vector3<f64>, Vector3<f64>)>,
}

impl LinkJacobian {
    fn new(model: &RobotModel, poses: &[Isometry3<f64>], world_from_root: &Isometry3<f64>, link: LinkId) -> Self {
        let mut columns = Vec::with_capacity(16);
        model.for_each_jacobian_column(poses, world_from_root, link, &Vector3::zeros(), |c, lin, ang| columns.push((c, lin, ang)));
        Self { origin: poses[link].translation.vector, columns }
    }

    /// The row nᵀ J(p) (the velocity of world point p along n).
    fn row_into(&self, p: &Vector3<f64>, n: &Vector3<f64>, sign: f64, out: &mut [f64]) {
        let m = (p - self.origin).cross(n);
        for (c, lin, ang) in &self.columns {
            out[*c] += sign * (n.dot(lin) + m.dot(ang));
        }
    }
}

impl SelfCollisionModel {
    /// A near pair's rows (module doc), or a floor link's.
    fn rows_of(&self, n: &Near, jacobians: &[Option<LinkJacobian>], poses: &[Isometry3<f64>], corners: &mut Vec<Vector3<f64>>, out: &mut StepRows) {
        let ja = jacobians[n.a].as_ref().expect("filled above");
        let jb = jacobians[n.b].as_ref().expect("filled above");
        if n.a == n.b {
            // floor: the lowest point's height
            ja.row_into(&n.contact.point_a, &Vector3::z(), 1.0, out.push(n.clearance_m - n.contact.gap_m));
            return;
        }
        let nab = n.contact.normal_ab;
        // gap = n·(q − p) for p on A, q on B: rows n·(J_B(q) − J_A(p))
        let row = |p: &Vector3<f64>, q: &Vector3<f64>, a: &mut [f64]| {
            jb.row_into(q, &nab, 1.0, a);
            ja.row_into(p, &nab, -1.0, a);
        };
        row(&n.contact.point_a, &n.contact.point_b, out.push(n.clearance_m - n.contact.gap_m));
        let limit = n.clearance_m + self.band_m;
        // corners of A's patch against B's support plane, then of B's against A's
        for (k, toward, on_a) in [(n.a, nab, true), (n.b, -nab, false)] {
            corners.clear();
            for part in &self.links[k].parts {
                part.patch(&poses[self.links[k].link], &toward, PATCH_TILT, corners);
            }
            for v in corners.iter() {
                let (p, q) = if on_a { (v, &n.contact.point_b) } else { (&n.contact.point_a, v) };
                let gap = nab.dot(&(q - p));
                if gap < limit && gap > n.contact.gap_m + 1e-6 {
                    row(p, q, out.push(n.clearance_m - gap));
                }
            }
        }
    }
}

impl StepConstraints for SelfCollisionModel {
    /// One row per pair at its witness points, plus one per corner of each side's contact patch
    /// against the other side's support plane (gap_v = n·(q_B − v) for a corner v of A), so a
    /// face turning about its edge is seen; for the floor, the lowest point's height.
    fn linearise(&self, model: &RobotModel, state: &IkState, poses: &[Isometry3<f64>], out: &mut StepRows) {
        let mut found = Vec::new();
        self.near_as_reference(poses, self.band_m, |n| found.push(n));
        // each involved link's Jacobian, once
        let mut jacobians: Vec<Option<LinkJacobian>> = (0..self.links.len()).map(|_| None).collect();
        for n in &found {
            for k in [n.a, n.b] {
                let link = self.links[k].link;
                jacobians[k].get_or_insert_with(|| LinkJacobian::new(model, poses, &state.world_from_root, link));
            }
        }
        let mut corners = Vec::new();
        let mut lin = self.linearisation.borrow_mut();
        lin.records.clear();
        lin.pair_record.clear();
        lin.pair_record.resize(self.pairs.len(), None);
        lin.floor_record.clear();
        lin.floor_record.resize(self.links.len(), None);
        for n in &found {
            let start = out.len();
            self.rows_of(n, &jacobians, poses, &mut corners, out);
            // remember this pair's (floor link's) rows and pose for `violation_near`
            let rows = start..out.len();
            let lin = &mut *lin;
            let slot = match n.pair {
                Some(k) => &mut lin.pair_record[k],
                None => &mut lin.floor_record[n.a],
            };
            match *slot {
                Some(r) => {
                    assert_eq!(lin.records[r].rows.end, rows.start, "a record's rows are written together");
                    lin.records[r].rows.end = rows.end;
                    lin.records[r].slack_m = lin.records[r].slack_m.min(n.contact.gap_m - n.clearance_m);
                }
                None => {
                    let pose_then = match n.pair {
                        Some(_) => poses[self.links[n.a].link].inverse() * poses[self.links[n.b].link],
                        None => poses[self.links[n.a].link],
                    };
                    let reach_m = self.links[n.b].reach_m;
                    *slot = Some(lin.records.len());
                    lin.records.push(Record { pair: n.pair, a: n.a, rows, pose_then, reach_m, slack_m: n.contact.gap_m - n.clearance_m });
                }
            }
        }
    }

    /// Pairs and floor links that got rows in the last linearisation and have moved less than
    /// `LINEAR_TRUST_M` since count by their rows, Σ max(0, b − a·moved); the rest by hull
    /// queries (the broad phases skip most).
    fn violation_near(&self, poses: &[Isometry3<f64>], rows: &StepRows, moved: &DVector<f64>, budget_m: f64) -> f64 {
        let lin = self.linearisation.borrow();
        let mut v = 0.0;
        // per record: judged by its rows (and their violation added) or not
        let judged: Vec<bool> = lin
            .records
            .iter()
            .map(|rec| {
                let near_then = self.moved_since(rec, poses) < LINEAR_TRUST_M;
                if near_then {
                    v += rows.violation(rec.rows.clone(), moved);
                }
                near_then
            })
            .collect();
        let by_rows = |slot: Option<&Option<usize>>| slot.copied().flatten().is_some_and(|r| judged[r]);
        // the hull queries stop once the sum passes the budget
        let left = Cell::new(budget_m - v);
        if left.get() <= 0.0 {
            return v;
        }
        let mut exact = 0.0;
        self.visit_near(
            poses,
            0.0,
            |k| !by_rows(lin.pair_record.get(k)),
            |l| !by_rows(lin.floor_record.get(l)),
            |n| {
                let c = (n.clearance_m - n.contact.gap_m).max(0.0);
                exact += c;
                left.set(left.get() - c);
            },
            None,
            Some(&left),
        );
        v + exact
    }

    /// Whether a linearised pair has moved past `LINEAR_TRUST_M` (time to linearise again).
    /// Only a pair that could now be within `LINEAR_TRUST_M` of its clearance counts: the rows
    /// of one still clearly apart do not bind, and `violation_near` queries it exactly.
    fn stale(&self, poses: &[Isometry3<f64>]) -> bool {
        let lin = self.linearisation.borrow();
        lin.records.iter().any(|r| {
            let moved = self.moved_since(r, poses);
            moved >= LINEAR_TRUST_M && r.slack_m - moved < LINEAR_TRUST_M
        })
    }

    /// Σ max(0, clearance − gap) over pairs and floor links (m).
    fn violation(&self, poses: &[Isometry3<f64>]) -> f64 {
        let mut v = 0.0;
        self.near(poses, 0.0, |n| v += (n.clearance_m - n.contact.gap_m).max(0.0));
        v
    }
}

