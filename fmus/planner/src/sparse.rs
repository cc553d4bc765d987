//! Sparse matrices for clarabel's QPs (differential IK and the throw), written from
//! `(row, column, value)` triplets.
//!
//! A [`Pattern`] is the compressed-column layout of a fixed sequence of triplet coordinates,
//! built once; [`Pattern::values`] scatters a new set of values given in the same order into
//! that layout. The throw optimiser builds its QP's pattern once per request and hands each
//! iteration's values to clarabel's in-place update (`DefaultSolver::update_A`), which keeps
//! the symbolic factorisation. Zeros are kept as structural entries so that the pattern does
//! not depend on the values.
//!
//! Written by hand: clarabel's `CscMatrix` has no triplet constructor, and nalgebra-sparse
//! would bring a second sparse type for these few lines.

use clarabel::algebra::CscMatrix;
use nalgebra::DMatrix;

/// The compressed-column layout of a sequence of triplet coordinates.
#[derive(Debug, Clone)]
pub struct Pattern {
    rows: usize,
    cols: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    coords: Vec<(usize, usize)>,
    /// For each triplet, its slot in `nzval` (`None`: below the diagonal of an upper-triangular
    /// pattern). Repeated coordinates share a slot and their values add up.
    slot: Vec<Option<usize>>,
}

impl Pattern {
    /// The layout of `coords` in a `rows x cols` matrix; with `triu`, only the entries on or
    /// above the diagonal (clarabel takes the upper triangle of the quadratic term).
    pub fn new(rows: usize, cols: usize, coords: &[(usize, usize)], triu: bool) -> Pattern {
        let mut order: Vec<usize> = (0..coords.len())
            .filter(|&i| !triu || coords[i].0 <= coords[i].1)
            .collect();
        order.sort_by_key(|&i| (coords[i].1, coords[i].0));
        let mut colptr = vec![0; cols + 1];
        let mut rowval = Vec::with_capacity(order.len());
        let mut slot = vec![None; coords.len()];
        let mut last: Option<(usize, usize)> = None;
        for &i in &order {
            let (r, c) = coords[i];
            assert!(
                r < rows && c < cols,
                "entry ({r}, {c}) outside {rows} x {cols}"
            );
            if last != Some((r, c)) {
                rowval.push(r);
                colptr[c + 1] += 1;
                last = Some((r, c));
            }
            slot[i] = Some(rowval.len() - 1);
        }
        for c in 0..cols {
            colptr[c + 1] += colptr[c];
        }
        Pattern {
            rows,
            cols,
            colptr,
            rowval,
            coords: coords.to_vec(),
            slot,
        }
    }

    /// Whether `coords` is the sequence this layout was built from.
    pub fn coords_match(&self, coords: &[(usize, usize)]) -> bool {
        self.coords == coords
    }

    /// The nonzero values of the layout for `values` (one per coordinate, in the order given
    /// to [`Pattern::new`]).
    pub fn values(&self, values: &[f64]) -> Vec<f64> {
        assert_eq!(values.len(), self.slot.len(), "one value per coordinate");
        let mut nz = vec![0.0; self.rowval.len()];
        for (v, s) in values.iter().zip(&self.slot) {
            if let Some(s) = s {
                nz[*s] += v;
            }
        }
        nz
    }

    /// The matrix with `values`.
    pub fn matrix(&self, values: &[f64]) -> CscMatrix<f64> {
        CscMatrix::new(
            self.rows,
            self.cols,
            self.colptr.clone(),
            self.rowval.clone(),
            self.values(values),
        )
    }
}

/// A matrix assembled entry by entry: coordinates and values in the order pushed.
#[derive(Debug, Clone, Default)]
pub struct Triplets {
    pub coords: Vec<(usize, usize)>,
    pub values: Vec<f64>,
}

impl Triplets {
    pub fn push(&mut self, row: usize, col: usize, value: f64) {
        self.coords.push((row, col));
        self.values.push(value);
    }

    pub fn clear(&mut self) {
        self.coords.clear();
        self.values.clear();
    }
}

/// A dense matrix as a sparse one without its zeros (upper triangle only with `triu`).
pub fn from_dense(m: &DMatrix<f64>, triu: bool) -> CscMatrix<f64> {
    let mut t = Triplets::default();
    for c in 0..m.ncols() {
        for r in 0..m.nrows() {
            if m[(r, c)] != 0.0 {
                t.push(r, c, m[(r, c)]);
            }
        }
    }
    Pattern::new(m.nrows(), m.ncols(), &t.coords, triu).matrix(&t.values)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triplets_become_the_dense_matrix_with_repeats_added() {
        let coords = [(0, 0), (2, 1), (1, 1), (2, 1), (0, 2), (1, 0)];
        let values = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let p = Pattern::new(3, 3, &coords, false);
        let m = p.matrix(&values);
        assert!(m.check_format().is_ok());
        let mut dense = DMatrix::zeros(3, 3);
        for ((r, c), v) in coords.iter().zip(values) {
            dense[(*r, *c)] += v;
        }
        for c in 0..3 {
            for k in m.colptr[c]..m.colptr[c + 1] {
                assert_eq!(m.nzval[k], dense[(m.rowval[k], c)]);
            }
        }
        assert_eq!(m.nzval.iter().sum::<f64>(), dense.sum());
        // the same layout takes other values, zeros kept as entries
        let again = p.values(&[0.0; 6]);
        assert_eq!(again.len(), m.nzval.len());
        // upper triangle only
        let u = Pattern::new(3, 3, &coords, true).matrix(&values);
        assert!(u.check_format().is_ok());
        assert_eq!(u.nzval.iter().sum::<f64>(), 1.0 + 3.0 + 5.0);
        assert_eq!(from_dense(&dense, false).nzval.len(), 5);
    }
}
