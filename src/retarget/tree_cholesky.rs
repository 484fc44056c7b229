//! Cholesky factorisation of a symmetric positive-definite matrix with branch-induced sparsity:
//! entry (a, b) may be non-zero only when column a is an ancestor of b in a tree, or b of a.
//!
//! The IK's normal matrix JᵀWJ + λ²I + w_p·P has that pattern on the tree of its step columns
//! (the root's six in a chain, then each joint below its parent joint): a task's Jacobian is
//! non-zero only on its link's ancestors. Factoring it as H = LᵀL with L lower triangular in a
//! parent-before-child order, eliminating the last column first, makes no fill-in (L has H's
//! pattern; Featherstone's LTL factorisation). L is stored packed on that pattern: each row
//! holds its ancestors' entries in ascending order, and since a row's ancestors form a chain,
//! the ancestors of its j-th ancestor are its first j, so each update of the factor is one
//! contiguous slice operation and the solves touch the pattern only (the IK's dual QP solves
//! once per entering row). No crate factors with a given elimination tree at this size
//! without a general sparse symbolic phase per call (written here in ~150 lines).

/// The tree of the columns and a factor of one matrix on it.
#[derive(Debug, Clone)]
pub struct TreeCholesky {
    n: usize,
    /// The parent of each column, as given (a cache can check it is the tree it wants).
    parent: Vec<Option<usize>>,
    /// Column at each position of the parent-before-child order, and the position of each column.
    column_at: Vec<usize>,
    position_of: Vec<usize>,
    /// The ancestors of each position, ascending: position k's are `ancestors[first[k]..first[k + 1]]`.
    /// They form a chain, so the ancestors of its j-th are its first j.
    ancestors: Vec<usize>,
    first: Vec<usize>,
    /// L's diagonal, and its off-diagonal entries packed like `ancestors`: L[k][ancestors[i]] is
    /// `l[i]` for i in position k's range (the pattern only: nothing else is stored).
    diagonal: Vec<f64>,
    l: Vec<f64>,
    /// Whether the order is the columns' own (no permutation in the solves).
    identity_order: bool,
}

/// The tree's shape was not a tree: a parent index out of range, or a cycle.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("column {column}'s parent chain is not a tree (parent out of range or a cycle)")]
pub struct NotATree {
    pub column: usize,
}

/// y −= s·x over two slices of one length.
fn sub_scaled(y: &mut [f64], s: f64, x: &[f64]) {
    for (v, u) in y.iter_mut().zip(x) {
        *v -= s * u;
    }
}

impl TreeCholesky {
    /// The tree from each column's parent (None for a root of the forest).
    pub fn new(parent: &[Option<usize>]) -> Result<Self, NotATree> {
        let n = parent.len();
        // depth of each column (its number of ancestors), found by walking up with a step limit
        let mut depth = vec![0usize; n];
        for c in 0..n {
            let mut at = parent[c];
            let mut d = 0;
            while let Some(p) = at {
                if p >= n || d >= n {
                    return Err(NotATree { column: c });
                }
                d += 1;
                at = parent[p];
            }
            depth[c] = d;
        }
        // parents before children: the columns' own order when it is one, else by depth
        let mut column_at: Vec<usize> = (0..n).collect();
        if !(0..n).all(|c| parent[c].is_none_or(|p| p < c)) {
            column_at.sort_by_key(|&c| (depth[c], c));
        }
        let mut position_of = vec![0; n];
        for (k, &c) in column_at.iter().enumerate() {
            position_of[c] = k;
        }
        let mut ancestors = Vec::new();
        let mut first = vec![0];
        for &c in &column_at {
            let start = ancestors.len();
            let mut at = parent[c];
            while let Some(p) = at {
                ancestors.push(position_of[p]);
                at = parent[p];
            }
            ancestors[start..].sort_unstable();
            first.push(ancestors.len());
        }
        let identity_order = column_at.iter().enumerate().all(|(k, &c)| k == c);
        let entries = ancestors.len();
        Ok(Self { n, parent: parent.to_vec(), column_at, position_of, ancestors, first, diagonal: vec![0.0; n], l: vec![0.0; entries], identity_order })
    }

    /// Whether this is the tree of these parents.
    pub fn is_tree_of(&self, parent: &[Option<usize>]) -> bool {
        self.parent == parent
    }

    /// Position k's ancestors (positions, ascending) and its range in `l`.
    fn range(&self, k: usize) -> std::ops::Range<usize> {
        self.first[k]..self.first[k + 1]
    }

    /// Factors the matrix whose entry (a, b) (columns, with a == b or a an ancestor of b or b of
    /// a) is `entry(a, b)`; entries outside the pattern are never asked for. False when the
    /// matrix is not positive definite (a pivot ≤ 0).
    ///
    /// Eliminating the last position k first: L[k][k] = √H[k][k], L[k][i] = H[k][i]/L[k][k]
    /// for its ancestors i, then H[i][j] −= L[k][i]·L[k][j] for ancestors j = i or above i
    /// (all of them k's ancestors, the first ones of its chain: the pattern, no fill-in).
    pub fn factor(&mut self, mut entry: impl FnMut(usize, usize) -> f64) -> bool {
        for k in 0..self.n {
            let ck = self.column_at[k];
            self.diagonal[k] = entry(ck, ck);
            for e in self.range(k) {
                self.l[e] = entry(ck, self.column_at[self.ancestors[e]]);
            }
        }
        for k in (0..self.n).rev() {
            let pivot = self.diagonal[k];
            if !(pivot > 0.0) {
                return false;
            }
            let d = pivot.sqrt();
            self.diagonal[k] = d;
            let range = self.range(k);
            let (above, from_k) = self.l.split_at_mut(range.start);
            let row_k = &mut from_k[..range.len()];
            for v in row_k.iter_mut() {
                *v /= d;
            }
            // the j-th ancestor i has the first j as its own: its row is updated on those
            for (j, &i) in self.ancestors[range].iter().enumerate() {
                let lki = row_k[j];
                self.diagonal[i] -= lki * lki;
                let start = self.first[i];
                sub_scaled(&mut above[start..start + j], lki, &row_k[..j]);
            }
        }
        true
    }

    /// x with H x = b for the last factored H (b and x indexed by column; `x` overwritten).
    pub fn solve_into(&self, b: &[f64], x: &mut [f64]) {
        if self.identity_order {
            x.copy_from_slice(b);
            self.solve_in_order(x);
        } else {
            let mut y: Vec<f64> = self.column_at.iter().map(|&c| b[c]).collect();
            self.solve_in_order(&mut y);
            for (k, &c) in self.column_at.iter().enumerate() {
                x[c] = y[k];
            }
        }
    }

    /// The two triangular solves on y (indexed by position): LᵀL y' = y.
    fn solve_in_order(&self, y: &mut [f64]) {
        // Lᵀ z = y: the last position first, passing its share up to its ancestors
        for k in (0..self.n).rev() {
            // a right-hand side on a few chains (a constraint row) leaves most positions zero here
            if y[k] == 0.0 {
                continue;
            }
            let yk = y[k] / self.diagonal[k];
            y[k] = yk;
            let range = self.range(k);
            for (&i, &lki) in self.ancestors[range.clone()].iter().zip(&self.l[range]) {
                y[i] -= yk * lki;
            }
        }
        // L x = z: ancestors first
        for k in 0..self.n {
            let range = self.range(k);
            let dot: f64 = self.ancestors[range.clone()].iter().zip(&self.l[range]).map(|(&i, &lki)| lki * y[i]).sum();
            y[k] = (y[k] - dot) / self.diagonal[k];
        }
    }

    /// xᵀHx = |Lx|² for the last factored H (x indexed by column).
    pub fn quadratic_form(&self, x: &[f64]) -> f64 {
        let permuted: Vec<f64>;
        let x = if self.identity_order {
            x
        } else {
            permuted = self.column_at.iter().map(|&c| x[c]).collect();
            &permuted
        };
        (0..self.n)
            .map(|k| {
                let range = self.range(k);
                let lx = self.diagonal[k] * x[k] + self.ancestors[range.clone()].iter().zip(&self.l[range]).map(|(&i, &lki)| lki * x[i]).sum::<f64>();
                lx * lx
            })
            .sum()
    }

    /// Whether columns a and b lie on one ancestor line (their entry may be non-zero).
    pub fn related(&self, a: usize, b: usize) -> bool {
        let (pa, pb) = (self.position_of[a], self.position_of[b]);
        pa == pb || self.ancestors[self.range(pa)].contains(&pb) || self.ancestors[self.range(pb)].contains(&pa)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};

    /// A random forest over n columns (each column's parent is an earlier column; `shuffle`d
    /// through a permutation, the factor has to reorder), and a random SPD matrix on it.
    fn random_case(rng: &mut rand::rngs::StdRng, n: usize, shuffle: bool) -> (Vec<Option<usize>>, DMatrix<f64>) {
        let mut perm: Vec<usize> = (0..n).collect();
        for i in (1..n).rev().filter(|_| shuffle) {
            perm.swap(i, rng.random_range(0..=i));
        }
        let mut parent = vec![None; n];
        for k in 1..n {
            if rng.random_bool(0.9) {
                parent[perm[k]] = Some(perm[rng.random_range(0..k)]);
            }
        }
        let tc = TreeCholesky::new(&parent).unwrap();
        // H = Σ over random "tasks" of jᵀj with j supported on a column and its ancestors, + ridge
        let mut h = DMatrix::<f64>::identity(n, n) * 1e-3;
        for _ in 0..2 * n {
            let leaf = rng.random_range(0..n);
            let mut j = DVector::<f64>::zeros(n);
            let mut at = Some(leaf);
            while let Some(c) = at {
                j[c] = rng.random_range(-1.0..1.0);
                at = parent[c];
            }
            h += &j * j.transpose();
        }
        for a in 0..n {
            for b in 0..n {
                assert!(tc.related(a, b) || h[(a, b)] == 0.0, "the generator keeps the pattern");
            }
        }
        (parent, h)
    }

    #[test]
    fn tree_factor_solves_like_a_dense_cholesky() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for case in 0..200 {
            let n = 1 + case % 40;
            let (parent, h) = random_case(&mut rng, n, case % 2 == 1);
            let mut tc = TreeCholesky::new(&parent).unwrap();
            // factored twice (another matrix on the same tree first): the storage is reused
            assert!(tc.factor(|a, b| if a == b { 2.0 + h[(a, b)] } else { -h[(a, b)] / 2.0 }));
            assert!(tc.factor(|a, b| h[(a, b)]));
            let b = DVector::<f64>::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
            let mut x = vec![0.0; n];
            tc.solve_into(b.as_slice(), &mut x);
            let dense = h.clone().cholesky().unwrap().solve(&b);
            let scale = dense.amax().max(1.0);
            for c in 0..n {
                assert!((x[c] - dense[c]).abs() < 1e-8 * scale, "case {case}: column {c}: {} vs {}", x[c], dense[c]);
            }
            let xv = DVector::from_column_slice(&x);
            let quad = xv.dot(&(&h * &xv));
            assert!((tc.quadratic_form(&x) - quad).abs() < 1e-9 * quad.abs().max(1.0), "case {case}: xᵀHx");
        }
    }

    #[test]
    fn tree_factor_refuses_an_indefinite_matrix_and_a_cycle_and_recovers() {
        let parent = vec![None, Some(0), Some(1)];
        let mut tc = TreeCholesky::new(&parent).unwrap();
        // [[1, 2, 0], [2, 1, 0], [0, 0, 1]] restricted to the chain: eigenvalue −1
        let h = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        assert!(!tc.factor(|a, b| h[(a, b)]));
        // the same storage factors the next matrix correctly after the failure
        let spd = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 3.0, 0.25, 0.5, 0.25, 2.0]);
        assert!(tc.factor(|a, b| spd[(a, b)]));
        let b = DVector::from_column_slice(&[1.0, -2.0, 0.5]);
        let mut x = vec![0.0; 3];
        tc.solve_into(b.as_slice(), &mut x);
        let dense = spd.clone().cholesky().unwrap().solve(&b);
        assert!((0..3).all(|c| (x[c] - dense[c]).abs() < 1e-12), "{x:?} vs {dense:?}");
        assert_eq!(TreeCholesky::new(&[Some(1), Some(0)]).unwrap_err(), NotATree { column: 0 });
    }
}
