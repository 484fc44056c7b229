//! The contact-aware root optimisation (the paper's GroundOptimizer, Z-up world): per frame a
//! root offset δ_t moves the whole body; the energy is quadratic in δ once the contacts and the
//! penetrating points are fixed, so each outer iteration is one sparse Cholesky solve.
//!
//! E(δ) = λ_slide Σ min(p_t−e … p_t+1+e)·|Δc_xy + δ_t+1,xy − δ_t,xy|² (a foot in contact stays)
//!      + λ_contact Σ p_t·(z_low + δ_t,z)²                            (… and touches the ground)
//!      + λ_pen Σ_{z+δ_z<0} (z + δ_t,z)²                               (no point under it)
//!      + λ_smooth Σ |a(r + δ)_t|²,  a(x)_t = x_t+1 − 2x_t + x_t−1     (root acceleration)
//!      + λ_aux Σ max(1 − P_t, m)·δ_tᵀ(α(I − vvᵀ) + β·vvᵀ)δ_t          (the camera's estimate)
//! with p the soft contacts (soft_contact.rs), e the slide's erosion (frames), P_t their sum
//! (≤ 1), v the viewing ray; δ_0 = 0
//! (the first frame stays at the world origin).

use nalgebra::{DVector, Vector3};
use nalgebra_sparse::{CooMatrix, CscMatrix, factorization::CscCholesky};

use super::contact_probabilities_moving;

/// Weights and contact shape (from `GroundSection`).
#[derive(Debug, Clone, Copy)]
pub struct GroundWeights {
    pub slide: f64,
    /// Frames a contact's slide weight is eroded by at each end (`slide_weights`).
    pub slide_erode_frames: usize,
    pub contact: f64,
    pub penetration: f64,
    pub smooth: f64,
    pub aux_across_view: f64,
    pub aux_along_view: f64,
    pub aux_floor: f64,
    pub contact_sigma_m: f64,
    pub contact_softmax_k: f64,
    /// σ_v of the contact's speed factor (m/s; ≤ 0: height only, the paper's form).
    pub contact_speed_sigma_m_per_s: f64,
    /// Frame interval (s).
    pub dt_s: f64,
    pub iterations: usize,
}

/// One person's per-frame input, world frame (m).
pub struct RootProblem<'a> {
    pub root: &'a [Vector3<f64>],
    /// Per frame, per foot (left, right): the sole points (heel, toe).
    pub feet: &'a [[Vec<Vector3<f64>>; 2]],
    /// Per frame, the unit viewing ray from the camera to the root.
    pub view: &'a [Vector3<f64>],
}

/// The offsets and the contacts they end with.
pub struct RootSolution {
    pub offsets: Vec<Vector3<f64>>,
    /// Per frame, per foot.
    pub contact: Vec<[f64; 2]>,
}

/// Sparse normal equations H·δ = −g, built from weighted scalar residuals.
struct Normal {
    n: usize,
    h: Vec<(usize, usize, f64)>,
    g: DVector<f64>,
}

impl Normal {
    fn new(n: usize) -> Self {
        Self { n, h: Vec::new(), g: DVector::zeros(n) }
    }

    /// Adds w·(Σ a_k·δ[i_k] + b)².
    fn residual(&mut self, w: f64, terms: &[(usize, f64)], b: f64) {
        if w <= 0.0 {
            return;
        }
        for &(i, ai) in terms {
            self.g[i] += w * ai * b;
            for &(j, aj) in terms {
                self.h.push((i, j, w * ai * aj));
            }
        }
    }

    fn solve(self) -> Option<DVector<f64>> {
        let mut coo = CooMatrix::new(self.n, self.n);
        for (i, j, v) in self.h {
            coo.push(i, j, v);
        }
        let csc = CscMatrix::from(&coo);
        let chol = CscCholesky::factor(&csc).ok()?;
        let x = chol.solve(&(-self.g));
        Some(x.column(0).into_owned())
    }
}

fn heights(feet: &[Vec<Vector3<f64>>; 2], dz: f64) -> [f64; 2] {
    [0, 1].map(|f| feet[f].iter().map(|p| p.z + dz).fold(f64::INFINITY, f64::min))
}

fn centre(points: &[Vector3<f64>]) -> Vector3<f64> {
    points.iter().sum::<Vector3<f64>>() / points.len().max(1) as f64
}

/// Contacts of every frame for offsets `delta` (speeds by central differences of the feet's
/// centres, offsets applied).
pub fn contacts(problem: &RootProblem, delta: &[Vector3<f64>], w: &GroundWeights) -> Vec<[f64; 2]> {
    let n = problem.feet.len();
    let at = |t: usize, f: usize| centre(&problem.feet[t][f]) + delta[t];
    (0..n)
        .map(|t| {
            let (a, b) = (t.saturating_sub(1), (t + 1).min(n - 1));
            let speed = [0, 1].map(|f| if b > a { ((at(b, f) - at(a, f)).xy().norm()) / ((b - a) as f64 * w.dt_s) } else { 0.0 });
            let p = contact_probabilities_moving(&heights(&problem.feet[t], delta[t].z), &speed, w.contact_sigma_m, w.contact_speed_sigma_m_per_s, w.contact_softmax_k);
            [p[0], p[1]]
        })
        .collect()
}

/// The slide term's weight of each step t → t+1 of foot `f` (before λ_slide): the least
/// contact over the frames t − e … t + 1 + e, e = `erode` (0: min(p_t, p_t+1), the paper's).
/// Eroding trusts only a contact's interior: its first and last frames carry the touchdown's
/// and the toe-off's motion, which the smoother blurs into the stance, and charging them drags
/// the root back (a sprint's path came out 12 % short).
fn slide_weights(p: &[[f64; 2]], f: usize, erode: usize) -> Vec<f64> {
    let n = p.len();
    (0..n.saturating_sub(1)).map(|t| (t.saturating_sub(erode)..=(t + 1 + erode).min(n - 1)).map(|u| p[u][f]).fold(f64::INFINITY, f64::min)).collect()
}

/// Solves for the offsets; `None` if the normal equations are singular.
pub fn optimise_root(problem: &RootProblem, w: &GroundWeights) -> Option<RootSolution> {
    let t_len = problem.root.len();
    let mut delta = vec![Vector3::zeros(); t_len];
    let ix = |t: usize, a: usize| 3 * t + a;
    for _ in 0..w.iterations.max(1) {
        let p = contacts(problem, &delta, w);
        let sw = [0, 1].map(|f| slide_weights(&p, f, w.slide_erode_frames));
        let mut ne = Normal::new(3 * t_len);
        for a in 0..3 {
            ne.residual(1e6, &[(ix(0, a), 1.0)], 0.0);
        }
        for t in 0..t_len {
            let feet = &problem.feet[t];
            let low = heights(feet, 0.0);
            for f in 0..2 {
                ne.residual(w.contact * p[t][f], &[(ix(t, 2), 1.0)], low[f]);
                for q in &feet[f] {
                    if q.z + delta[t].z < 0.0 {
                        ne.residual(w.penetration, &[(ix(t, 2), 1.0)], q.z);
                    }
                }
                if t + 1 < t_len {
                    let dc = centre(&problem.feet[t + 1][f]) - centre(&feet[f]);
                    let wt = w.slide * sw[f][t];
                    for a in 0..2 {
                        ne.residual(wt, &[(ix(t + 1, a), 1.0), (ix(t, a), -1.0)], dc[a]);
                    }
                }
            }
            if t >= 1 && t + 1 < t_len {
                let acc = problem.root[t + 1] - 2.0 * problem.root[t] + problem.root[t - 1];
                for a in 0..3 {
                    ne.residual(w.smooth, &[(ix(t + 1, a), 1.0), (ix(t, a), -2.0), (ix(t - 1, a), 1.0)], acc[a]);
                }
            }
            // the camera prior in the ray's frame: along v (depth) and across it
            let v = problem.view[t].try_normalize(1e-9).unwrap_or_else(Vector3::x);
            let e1 = v.cross(&Vector3::z()).try_normalize(1e-9).unwrap_or_else(|| v.cross(&Vector3::x()).normalize());
            let e2 = v.cross(&e1);
            let m = (1.0 - (p[t][0] + p[t][1]).min(1.0)).max(w.aux_floor);
            for (dir, weight) in [(v, w.aux_along_view), (e1, w.aux_across_view), (e2, w.aux_across_view)] {
                ne.residual(weight * m, &[(ix(t, 0), dir.x), (ix(t, 1), dir.y), (ix(t, 2), dir.z)], 0.0);
            }
        }
        let x = ne.solve()?;
        delta = (0..t_len).map(|t| Vector3::new(x[ix(t, 0)], x[ix(t, 1)], x[ix(t, 2)])).collect();
    }
    let contact = contacts(problem, &delta, w);
    Some(RootSolution { offsets: delta, contact })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weights() -> GroundWeights {
        GroundWeights {
            slide: 100.0,
            slide_erode_frames: 1,
            contact: 100.0,
            penetration: 1000.0,
            smooth: 10.0,
            aux_across_view: 1.0,
            aux_along_view: 0.25,
            aux_floor: 0.05,
            contact_sigma_m: 0.05,
            contact_softmax_k: 10.0,
            contact_speed_sigma_m_per_s: 1.0,
            dt_s: 1.0 / 30.0,
            iterations: 1,
        }
    }

    /// A person standing still, seen with a white depth jitter of `jitter` m along the ray x
    /// and 2 cm above the floor: root and feet shake together.
    fn standing(frames: usize, jitter: f64) -> (Vec<Vector3<f64>>, Vec<[Vec<Vector3<f64>>; 2]>, Vec<Vector3<f64>>) {
        let mut rng = 12345u64;
        let mut noise = || {
            rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0
        };
        let (mut root, mut feet, mut view) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..frames {
            let e = Vector3::new(jitter * noise(), 0.0, 0.0);
            root.push(Vector3::new(0.0, 0.0, 0.95) + e);
            let foot = |y: f64| vec![Vector3::new(-0.05, y, 0.02) + e, Vector3::new(0.15, y, 0.02) + e];
            feet.push([foot(0.1), foot(-0.1)]);
            view.push(Vector3::x());
        }
        (root, feet, view)
    }

    /// The energy of the module doc with the contacts and the penetrating set held fixed.
    fn energy(p: &RootProblem, d: &[Vector3<f64>], c: &[[f64; 2]], w: &GroundWeights) -> f64 {
        let mut e = 1e6 * d[0].norm_squared();
        for t in 0..d.len() {
            for f in 0..2 {
                let low = p.feet[t][f].iter().map(|q| q.z).fold(f64::INFINITY, f64::min);
                e += w.contact * c[t][f] * (low + d[t].z).powi(2);
                if t + 1 < d.len() {
                    let dc = centre(&p.feet[t + 1][f]) - centre(&p.feet[t][f]) + d[t + 1] - d[t];
                    let (a, b) = (t.saturating_sub(w.slide_erode_frames), (t + 1 + w.slide_erode_frames).min(d.len() - 1));
                    let least = c[a..=b].iter().map(|x| x[f]).fold(f64::INFINITY, f64::min);
                    e += w.slide * least * (dc.x * dc.x + dc.y * dc.y);
                }
            }
            if t >= 1 && t + 1 < d.len() {
                let a = (p.root[t + 1] + d[t + 1]) - 2.0 * (p.root[t] + d[t]) + (p.root[t - 1] + d[t - 1]);
                e += w.smooth * a.norm_squared();
            }
            let v = p.view[t].normalize();
            let m = (1.0 - (c[t][0] + c[t][1]).min(1.0)).max(w.aux_floor);
            let along = v.dot(&d[t]);
            e += m * (w.aux_along_view * along * along + w.aux_across_view * (d[t] - v * along).norm_squared());
        }
        e
    }

    #[test]
    fn the_solution_is_a_stationary_point_of_the_stated_energy() {
        let (root, feet, view) = standing(12, 0.03);
        let p = RootProblem { root: &root, feet: &feet, view: &view };
        let w = weights();
        let s = optimise_root(&p, &w).unwrap();
        let c = contacts(&p, &vec![Vector3::zeros(); root.len()], &w);
        // no point under the floor here, so the energy is the quadratic the solver minimised
        let h = 1e-6;
        for t in 0..root.len() {
            for a in 0..3 {
                let mut plus = s.offsets.clone();
                plus[t][a] += h;
                let mut minus = s.offsets.clone();
                minus[t][a] -= h;
                let g = (energy(&p, &plus, &c, &w) - energy(&p, &minus, &c, &w)) / (2.0 * h);
                assert!(g.abs() < 1e-4, "dE/dδ[{t}][{a}] = {g}");
            }
        }
    }

    #[test]
    fn a_jittering_standing_person_stops_sliding_and_stands_on_the_floor() {
        let (root, feet, view) = standing(60, 0.03);
        let p = RootProblem { root: &root, feet: &feet, view: &view };
        let w = GroundWeights { iterations: 3, ..weights() };
        let s = optimise_root(&p, &w).unwrap();
        let slide = |d: &[Vector3<f64>]| (1..d.len()).map(|t| (centre(&feet[t][0]) + d[t] - centre(&feet[t - 1][0]) - d[t - 1]).xy().norm()).sum::<f64>() / (d.len() - 1) as f64;
        let before = slide(&vec![Vector3::zeros(); 60]);
        let after = slide(&s.offsets);
        println!("foot slide {:.1} → {:.2} mm/frame", 1000.0 * before, 1000.0 * after);
        assert!(after < 0.1 * before, "{before} → {after}");
        for (t, d) in s.offsets.iter().enumerate().skip(1) {
            assert!((feet[t][0][0].z + d.z).abs() < 0.005, "frame {t}: sole {:.3} m", feet[t][0][0].z + d.z);
        }
        assert!(s.contact.iter().all(|c| (c[0] - 0.5).abs() < 0.05 && (c[1] - 0.5).abs() < 0.05));
    }

    #[test]
    fn an_eroded_slide_weight_charges_only_a_contacts_interior() {
        let p: Vec<[f64; 2]> = [0.0, 0.2, 1.0, 1.0, 1.0, 1.0, 0.3, 0.0].iter().map(|&x| [x, 1.0]).collect();
        assert_eq!(slide_weights(&p, 0, 0), vec![0.0, 0.2, 1.0, 1.0, 1.0, 0.3, 0.0]);
        assert_eq!(slide_weights(&p, 0, 1), vec![0.0, 0.0, 0.2, 1.0, 0.3, 0.0, 0.0]);
        assert_eq!(slide_weights(&p, 1, 2), vec![1.0; 7], "the other foot stands throughout");
    }

    /// A runner at 3 m/s whose seen foot is down from frame 10 to 20 but, blurred by the
    /// smoother, still moves at 1 m/s over its first and last two frames.
    fn runner() -> (Vec<Vector3<f64>>, Vec<[Vec<Vector3<f64>>; 2]>, Vec<Vector3<f64>>) {
        let (mut root, mut feet, mut view) = (Vec::new(), Vec::new(), Vec::new());
        let mut foot_x = 0.0;
        for t in 0..30 {
            let x = 0.1 * t as f64;
            root.push(Vector3::new(x, 0.0, 0.95));
            let (speed, z) = match t {
                10 | 11 | 19 | 20 => (1.0, 0.0),
                12..=18 => (0.0, 0.0),
                _ => (6.0, 0.3),
            };
            foot_x += speed / 30.0;
            let foot = |fx: f64, y: f64, z: f64| vec![Vector3::new(fx - 0.1, y, z), Vector3::new(fx + 0.1, y, z)];
            feet.push([foot(foot_x, 0.1, z), foot(x, -0.1, 0.5)]);
            view.push(Vector3::y());
        }
        (root, feet, view)
    }

    #[test]
    fn a_blurred_touchdown_does_not_drag_a_runners_root_back() {
        let (root, feet, view) = runner();
        let p = RootProblem { root: &root, feet: &feet, view: &view };
        let lag = |erode: usize| {
            let s = optimise_root(&p, &GroundWeights { slide_erode_frames: erode, iterations: 3, smooth: 100.0, aux_floor: 0.5, ..weights() }).unwrap();
            s.offsets.iter().map(|d| -d.x).fold(0.0, f64::max)
        };
        let (paper, eroded) = (lag(0), lag(1));
        println!("root left behind at most: {:.0} mm (min(p_t, p_t+1)), {:.0} mm (eroded by 1)", 1000.0 * paper, 1000.0 * eroded);
        // the blurred edges move the seen foot 4 × 33 mm; charged, the root gives centimetres of it up
        assert!(paper > 0.015, "the paper's weight should drag the root back: {paper}");
        assert!(eroded < 0.5 * paper, "{eroded} against {paper}");
    }
}
