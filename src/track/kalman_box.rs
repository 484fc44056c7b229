//! SORT's constant-velocity Kalman filter on one bounding box.
//!
//! State x = [u, v, s, r, u̇, v̇, ṡ]: box centre (px), area s (px²), aspect ratio r = w/h, and
//! the rates of the first three (per frame); r is taken as constant. Measurement z = [u, v, s, r].
//! Predict: x ← F·x, P ← F·P·Fᵀ + Q. Update: K = P·Hᵀ(H·P·Hᵀ + R)⁻¹, x ← x + K(z − Hx),
//! P ← (I − K·H)·P. Noise as SORT (Bewley et al. 2016): R = diag(1, 1, 10, 10); P₀ = 10·I with
//! the unobserved rates at 10⁴; Q = I with the rates at 10⁻² and ṡ at 10⁻⁴.

use nalgebra::{SMatrix, SVector};

/// A box in pixels, corners (x1, y1) top-left and (x2, y2) bottom-right.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PixelBox {
    pub x1: f64,
    pub y1: f64,
    pub x2: f64,
    pub y2: f64,
}

impl PixelBox {
    pub fn area(&self) -> f64 {
        (self.x2 - self.x1).max(0.0) * (self.y2 - self.y1).max(0.0)
    }

    /// Intersection over union (0 for disjoint or empty boxes).
    pub fn iou(&self, other: &PixelBox) -> f64 {
        let w = (self.x2.min(other.x2) - self.x1.max(other.x1)).max(0.0);
        let h = (self.y2.min(other.y2) - self.y1.max(other.y1)).max(0.0);
        let inter = w * h;
        let union = self.area() + other.area() - inter;
        if union > 0.0 { inter / union } else { 0.0 }
    }

    /// [u, v, s, r]: centre, area and aspect ratio.
    pub fn to_measurement(&self) -> SVector<f64, 4> {
        let (w, h) = (self.x2 - self.x1, self.y2 - self.y1);
        SVector::<f64, 4>::new(self.x1 + w / 2.0, self.y1 + h / 2.0, w * h, w / h.max(1e-9))
    }

    /// The box of a state's [u, v, s, r] (w = √(s·r), h = s / w).
    pub fn from_state(u: f64, v: f64, s: f64, r: f64) -> Self {
        let w = (s.max(0.0) * r.max(0.0)).sqrt();
        let h = if w > 0.0 { s / w } else { 0.0 };
        Self { x1: u - w / 2.0, y1: v - h / 2.0, x2: u + w / 2.0, y2: v + h / 2.0 }
    }
}

type M7 = SMatrix<f64, 7, 7>;

/// One box's filter.
#[derive(Debug, Clone)]
pub struct KalmanBox {
    pub x: SVector<f64, 7>,
    pub p: M7,
}

fn transition() -> M7 {
    let mut f = M7::identity();
    for k in 0..3 {
        f[(k, k + 4)] = 1.0;
    }
    f
}

fn observation() -> SMatrix<f64, 4, 7> {
    let mut h = SMatrix::<f64, 4, 7>::zeros();
    for k in 0..4 {
        h[(k, k)] = 1.0;
    }
    h
}

impl KalmanBox {
    pub fn new(first: &PixelBox) -> Self {
        let z = first.to_measurement();
        let mut x = SVector::<f64, 7>::zeros();
        x.fixed_rows_mut::<4>(0).copy_from(&z);
        let mut p = M7::identity() * 10.0;
        for k in 4..7 {
            p[(k, k)] = 1e4;
        }
        Self { x, p }
    }

    fn process_noise() -> M7 {
        let mut q = M7::identity();
        for k in 4..7 {
            q[(k, k)] = 1e-2;
        }
        q[(6, 6)] = 1e-4;
        q
    }

    /// Advances one frame; an area that would turn negative stops shrinking first.
    pub fn predict(&mut self) -> PixelBox {
        if self.x[2] + self.x[6] <= 0.0 {
            self.x[6] = 0.0;
        }
        let f = transition();
        self.x = f * self.x;
        self.p = f * self.p * f.transpose() + Self::process_noise();
        self.current()
    }

    /// Corrects with a measured box.
    pub fn update(&mut self, measured: &PixelBox) {
        let h = observation();
        let r = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::new(1.0, 1.0, 10.0, 10.0));
        let innovation = measured.to_measurement() - h * self.x;
        let s = h * self.p * h.transpose() + r;
        // S is symmetric positive definite (P is, R is)
        let Some(s_inv) = s.cholesky().map(|c| c.inverse()) else { return };
        let k = self.p * h.transpose() * s_inv;
        self.x += k * innovation;
        self.p = (M7::identity() - k * h) * self.p;
    }

    pub fn current(&self) -> PixelBox {
        PixelBox::from_state(self.x[0], self.x[1], self.x[2], self.x[3])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_of_hand_made_boxes() {
        let a = PixelBox { x1: 0.0, y1: 0.0, x2: 10.0, y2: 10.0 };
        let b = PixelBox { x1: 5.0, y1: 0.0, x2: 15.0, y2: 10.0 };
        assert!((a.iou(&b) - 50.0 / 150.0).abs() < 1e-12);
        assert_eq!(a.iou(&PixelBox { x1: 20.0, y1: 20.0, x2: 30.0, y2: 30.0 }), 0.0);
        assert!((a.iou(&a) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn measurement_and_state_round_trip() {
        let b = PixelBox { x1: 10.0, y1: 20.0, x2: 50.0, y2: 100.0 };
        let z = b.to_measurement();
        assert_eq!((z[0], z[1], z[2], z[3]), (30.0, 60.0, 3200.0, 0.5));
        let back = PixelBox::from_state(z[0], z[1], z[2], z[3]);
        assert!((back.x1 - 10.0).abs() < 1e-9 && (back.y2 - 100.0).abs() < 1e-9);
    }

    /// Hand-computed: the first predict only grows P (x has no rate yet); the first update of
    /// u by a 4 px offset moves it by 4·P/(P + R) with P = 10 + 10⁴ + 1 (predicted variance of
    /// u: P_uu + P_u̇u̇ + Q_uu) and R = 1, and moves u̇ by 4·P_uu̇/(P + R) with P_uu̇ = 10⁴.
    #[test]
    fn predict_and_update_match_hand_computed_values() {
        let b = PixelBox { x1: 0.0, y1: 0.0, x2: 20.0, y2: 40.0 };
        let mut k = KalmanBox::new(&b);
        let predicted = k.predict();
        assert!((predicted.x1 - 0.0).abs() < 1e-12 && (predicted.y2 - 40.0).abs() < 1e-12);
        let p_uu = 10.0 + 1e4 + 1.0;
        assert!((k.p[(0, 0)] - p_uu).abs() < 1e-9, "{}", k.p[(0, 0)]);
        assert!((k.p[(0, 4)] - 1e4).abs() < 1e-9);
        let moved = PixelBox { x1: 4.0, y1: 0.0, x2: 24.0, y2: 40.0 };
        k.update(&moved);
        let gain = p_uu / (p_uu + 1.0);
        assert!((k.x[0] - (10.0 + 4.0 * gain)).abs() < 1e-9, "{}", k.x[0]);
        assert!((k.x[4] - 4.0 * 1e4 / (p_uu + 1.0)).abs() < 1e-9, "{}", k.x[4]);
        // the posterior variance of u is P·R/(P + R)
        assert!((k.p[(0, 0)] - p_uu / (p_uu + 1.0)).abs() < 1e-9);
    }

    #[test]
    fn a_box_moving_at_constant_speed_is_predicted_ahead() {
        let mut k = KalmanBox::new(&PixelBox { x1: 0.0, y1: 0.0, x2: 20.0, y2: 40.0 });
        for t in 1..20 {
            k.predict();
            let dx = 3.0 * t as f64;
            k.update(&PixelBox { x1: dx, y1: 0.0, x2: 20.0 + dx, y2: 40.0 });
        }
        let next = k.predict();
        assert!((next.x1 - 60.0).abs() < 0.5, "{}", next.x1);
    }
}
