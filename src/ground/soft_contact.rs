//! Soft foot contact (the paper's GroundOptimizer): per foot w = exp(−d²/2σ_h²) from its sole
//! height d above the ground, α = softmax(k·w) over the feet, p_c = w·α. One foot down → ≈ 1 for
//! it; both down → split; a foot in the air → ≈ 0.

/// Contact probabilities of the feet (any number) from their heights above the ground (m).
pub fn contact_probabilities(heights_m: &[f64], sigma_m: f64, k: f64) -> Vec<f64> {
    let w: Vec<f64> = heights_m.iter().map(|d| (-d * d / (2.0 * sigma_m * sigma_m)).exp()).collect();
    softmax_weighted(&w, k)
}

/// mimic's extension: w also falls with the foot's horizontal speed, w = exp(−d²/2σ_h²)·
/// exp(−v²/2σ_v²). In walking the swing toe passes 2–5 cm over the ground, within σ_h, at
/// 3–4 m/s; a stance foot estimated from video moves ~0.3 m/s (FACTS §7). σ_v ≤ 0 = height only.
pub fn contact_probabilities_moving(heights_m: &[f64], speeds_m_per_s: &[f64], sigma_m: f64, sigma_v: f64, k: f64) -> Vec<f64> {
    let w: Vec<f64> = heights_m.iter().zip(speeds_m_per_s).map(|(d, v)| contact_likelihood(*d, *v, sigma_m, sigma_v)).collect();
    softmax_weighted(&w, k)
}

/// One foot's w = exp(−d²/2σ_h²)·exp(−v²/2σ_v²) before the softmax: ≈ 1 for every foot that is
/// down and still (both feet in double stance, where p splits or goes to the lower foot).
pub fn contact_likelihood(height_m: f64, speed_m_per_s: f64, sigma_m: f64, sigma_v: f64) -> f64 {
    let still = if sigma_v > 0.0 { (-speed_m_per_s * speed_m_per_s / (2.0 * sigma_v * sigma_v)).exp() } else { 1.0 };
    (-height_m * height_m / (2.0 * sigma_m * sigma_m)).exp() * still
}

/// p_i = w_i·softmax(k·w)_i.
fn softmax_weighted(w: &[f64], k: f64) -> Vec<f64> {
    let top = w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let e: Vec<f64> = w.iter().map(|x| (k * (x - top)).exp()).collect();
    let sum: f64 = e.iter().sum();
    w.iter().zip(&e).map(|(wi, ei)| wi * ei / sum).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_foot_down_is_in_contact_both_down_split_and_a_raised_foot_is_not() {
        let (s, k) = (0.05, 10.0);
        let one = contact_probabilities(&[0.0, 0.3], s, k);
        assert!(one[0] > 0.999 && one[1] < 1e-6, "{one:?}");
        let both = contact_probabilities(&[0.0, 0.0], s, k);
        assert!((both[0] - 0.5).abs() < 1e-12 && (both[1] - 0.5).abs() < 1e-12, "{both:?}");
        let air = contact_probabilities(&[0.4, 0.5], s, k);
        assert!(air.iter().all(|p| *p < 1e-6), "{air:?}");
        // the formula, by hand, at one σ: w = e^(−1/2)
        let w = (-0.5f64).exp();
        let p = contact_probabilities(&[0.05, 0.3], s, k);
        let w2 = (-0.3f64 * 0.3 / (2.0 * 0.05 * 0.05)).exp();
        let alpha = (k * w).exp() / ((k * w).exp() + (k * w2).exp());
        assert!((p[0] - w * alpha).abs() < 1e-12);
    }

    #[test]
    fn a_fast_foot_near_the_ground_is_not_in_contact() {
        let p = contact_probabilities_moving(&[0.02, 0.0], &[3.5, 0.2], 0.05, 1.0, 10.0);
        assert!(p[0] < 0.01 && p[1] > 0.95, "{p:?}");
        let plain = contact_probabilities_moving(&[0.02, 0.0], &[3.5, 0.2], 0.05, 0.0, 10.0);
        assert_eq!(plain, contact_probabilities(&[0.02, 0.0], 0.05, 10.0));
    }
}
