//! The solver's linearised inequality rows a·Δ ≥ b on its step Δ (root linear, root angular,
//! joints), stored flat: one buffer for every row, kept across linearisations (a frame
//! re-linearises a few times per solve and each row is a 35-wide vector).

use nalgebra::{DVector, DVectorView};

/// Rows a·Δ ≥ b, each `cols` wide.
#[derive(Debug, Clone, Default)]
pub struct StepRows {
    cols: usize,
    a: Vec<f64>,
    b: Vec<f64>,
}

impl StepRows {
    /// No rows, each to be `cols` wide.
    pub fn new(cols: usize) -> Self {
        Self { cols, a: Vec::new(), b: Vec::new() }
    }

    /// Drops every row (keeping the buffers).
    pub fn clear(&mut self) {
        self.a.clear();
        self.b.clear();
    }

    pub fn len(&self) -> usize {
        self.b.len()
    }

    pub fn is_empty(&self) -> bool {
        self.b.is_empty()
    }

    /// Appends the row a·Δ ≥ b with a = 0 and returns a to be filled.
    pub fn push(&mut self, b: f64) -> &mut [f64] {
        let start = self.a.len();
        self.a.resize(start + self.cols, 0.0);
        self.b.push(b);
        &mut self.a[start..]
    }

    /// Row k's a.
    pub fn a(&self, k: usize) -> &[f64] {
        &self.a[k * self.cols..(k + 1) * self.cols]
    }

    /// Row k's b.
    pub fn b(&self, k: usize) -> f64 {
        self.b[k]
    }

    /// Row k's a·v (nalgebra's dot, so sums come out as they did with one vector per row).
    pub fn dot(&self, k: usize, v: &DVector<f64>) -> f64 {
        DVectorView::from_slice(self.a(k), self.cols).dot(v)
    }

    /// Σ max(0, b − a·v) over rows `range` (the violation of a step v).
    pub fn violation(&self, range: std::ops::Range<usize>, v: &DVector<f64>) -> f64 {
        range.map(|k| (self.b[k] - self.dot(k, v)).max(0.0)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_read_back_as_pushed_and_clear_keeps_the_width() {
        let mut rows = StepRows::new(3);
        rows.push(1.0).copy_from_slice(&[1.0, 2.0, 3.0]);
        rows.push(-2.0)[1] = 4.0;
        assert_eq!((rows.len(), rows.a(0), rows.a(1), rows.b(1)), (2, &[1.0, 2.0, 3.0][..], &[0.0, 4.0, 0.0][..], -2.0));
        let v = DVector::from_vec(vec![1.0, 1.0, 1.0]);
        // row 0: 1 − 6 < 0 → 0; row 1: −2 − 4 < 0 → 0; with v = −1: 1 + 6 = 7 and −2 + 4 = 2
        assert_eq!(rows.violation(0..2, &v), 0.0);
        assert_eq!(rows.violation(0..2, &(-v)), 9.0);
        rows.clear();
        assert!(rows.is_empty());
        assert_eq!(rows.push(0.0).len(), 3);
    }
}
