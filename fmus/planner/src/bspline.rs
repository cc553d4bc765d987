//! Clamped cubic B-splines in joint space, the trajectory representation of the throw.
//!
//! `q(s) = sum_k B_k(s) P_k` for `s` in `[0, 1]` with `n` control points `P_k` (7-vectors) and
//! a clamped uniform knot vector (the curve starts at `P_0` and ends at `P_{n-1}`). A trajectory
//! of duration `T` is `q(t) = q(t / T)`, so `qd = q'(s) / T`, `qdd = q''(s) / T^2`.
//!
//! Everything the optimiser needs is linear in the control points for a fixed `T`:
//! [`Spline::basis`] gives the weights of `q`, `q'`, `q''` at any `s`, and the derivative
//! control points (differences of `P`) bound the derivative everywhere (convex hull property),
//! which turns velocity and acceleration limits into linear constraints ([`Spline::velocity_rows`],
//! [`Spline::acceleration_rows`]).
//!
//! Written by hand: the few B-spline crates on crates.io do not expose the basis weights, which
//! is what a QP needs.

use models::N_JOINTS;

/// Degree of the spline.
pub const DEGREE: usize = 3;

/// A clamped uniform cubic B-spline basis with `n` control points.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Spline {
    pub n: usize,
    pub knots: Vec<f64>,
}

impl Spline {
    /// `n >= 4` control points.
    pub fn new(n: usize) -> Spline {
        assert!(n > DEGREE, "a cubic needs at least 4 control points");
        let inner = n - DEGREE; // number of spans
        let mut knots = vec![0.0; DEGREE + 1];
        for i in 1..inner {
            knots.push(i as f64 / inner as f64);
        }
        knots.extend(std::iter::repeat_n(1.0, DEGREE + 1));
        Spline { n, knots }
    }

    /// Index of the knot span containing `s` (clamped to the last span at `s = 1`).
    fn span(&self, s: f64) -> usize {
        let s = s.clamp(0.0, 1.0);
        let last = self.n - 1;
        if s >= 1.0 {
            return last;
        }
        let mut k = DEGREE;
        while k < last && self.knots[k + 1] <= s {
            k += 1;
        }
        k
    }

    /// Weights of every control point in `q(s)`, `q'(s)`, `q''(s)` (Cox-de Boor with
    /// derivatives, "The NURBS Book" A2.3).
    pub fn basis(&self, s: f64) -> [Vec<f64>; 3] {
        let s = s.clamp(0.0, 1.0);
        let span = self.span(s);
        let p = DEGREE;
        let u = &self.knots;
        // ndu: basis functions and knot differences
        let mut ndu = [[0.0f64; DEGREE + 1]; DEGREE + 1];
        let mut left = [0.0; DEGREE + 1];
        let mut right = [0.0; DEGREE + 1];
        ndu[0][0] = 1.0;
        for j in 1..=p {
            left[j] = s - u[span + 1 - j];
            right[j] = u[span + j] - s;
            let mut saved = 0.0;
            for r in 0..j {
                ndu[j][r] = right[r + 1] + left[j - r];
                let temp = ndu[r][j - 1] / ndu[j][r];
                ndu[r][j] = saved + right[r + 1] * temp;
                saved = left[j - r] * temp;
            }
            ndu[j][j] = saved;
        }
        let mut ders = [[0.0f64; DEGREE + 1]; 3];
        for j in 0..=p {
            ders[0][j] = ndu[j][p];
        }
        let mut a = [[0.0f64; DEGREE + 1]; 2];
        for r in 0..=p {
            let (mut s1, mut s2) = (0usize, 1usize);
            a[0][0] = 1.0;
            for k in 1..=2usize {
                let mut d = 0.0;
                let rk = r as isize - k as isize;
                let pk = p - k;
                if r >= k {
                    a[s2][0] = a[s1][0] / ndu[pk + 1][rk as usize];
                    d = a[s2][0] * ndu[rk as usize][pk];
                }
                let j1 = if rk >= -1 { 1 } else { (-rk) as usize };
                let j2 = if r as isize - 1 <= pk as isize {
                    k - 1
                } else {
                    p - r
                };
                for j in j1..=j2 {
                    let idx = (rk + j as isize) as usize;
                    a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][idx];
                    d += a[s2][j] * ndu[idx][pk];
                }
                if r <= pk {
                    a[s2][k] = -a[s1][k - 1] / ndu[pk + 1][r];
                    d += a[s2][k] * ndu[r][pk];
                }
                ders[k][r] = d;
                std::mem::swap(&mut s1, &mut s2);
            }
        }
        let mut factor = p as f64;
        for (k, row) in ders.iter_mut().enumerate().skip(1) {
            for v in row.iter_mut() {
                *v *= factor;
            }
            factor *= (p - k) as f64;
        }
        let mut out = [vec![0.0; self.n], vec![0.0; self.n], vec![0.0; self.n]];
        for (k, row) in ders.iter().enumerate() {
            for j in 0..=p {
                out[k][span - p + j] = row[j];
            }
        }
        out
    }

    /// Evaluates a spline with control points `cp` (each a 7-vector): `(q, q', q'')` at `s`.
    pub fn eval(&self, cp: &[[f64; N_JOINTS]], s: f64) -> [[f64; N_JOINTS]; 3] {
        let b = self.basis(s);
        std::array::from_fn(|d| {
            std::array::from_fn(|j| (0..self.n).map(|k| b[d][k] * cp[k][j]).sum())
        })
    }

    /// The first-derivative control points are `c_k (P_{k+1} - P_k)` with
    /// `c_k = 3 / (u_{k+4} - u_{k+1})`; the derivative curve lies in their convex hull. Returns
    /// `(k, c_k)` for k = 0..n-1: `q'(s)` is bounded by `c_k (P_{k+1} - P_k)` over all k.
    pub fn velocity_rows(&self) -> Vec<(usize, f64)> {
        (0..self.n - 1)
            .map(|k| {
                (
                    k,
                    DEGREE as f64 / (self.knots[k + DEGREE + 1] - self.knots[k + 1]),
                )
            })
            .collect()
    }

    /// Second-derivative control points as weights on `P`: row `k` is
    /// `w_k,k P_k + w_k,k+1 P_{k+1} + w_k,k+2 P_{k+2}`; `q''(s)` lies in their convex hull.
    pub fn acceleration_rows(&self) -> Vec<[(usize, f64); 3]> {
        let v = self.velocity_rows();
        (0..self.n - 2)
            .map(|k| {
                let c = (DEGREE - 1) as f64 / (self.knots[k + DEGREE + 1] - self.knots[k + 2]);
                let (a, b) = (v[k].1, v[k + 1].1);
                // c (Q_{k+1} - Q_k), Q_k = a (P_{k+1} - P_k)
                [(k, c * a), (k + 1, -c * (a + b)), (k + 2, c * b)]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_cp(n: usize) -> Vec<[f64; N_JOINTS]> {
        (0..n)
            .map(|k| std::array::from_fn(|j| ((k * 7 + j) as f64 * 0.37).sin()))
            .collect()
    }

    #[test]
    fn partition_of_unity_and_clamped_ends() {
        for n in [4, 6, 10, 15] {
            let sp = Spline::new(n);
            for i in 0..=200 {
                let s = i as f64 / 200.0;
                let b = sp.basis(s);
                assert!((b[0].iter().sum::<f64>() - 1.0).abs() < 1e-12);
                assert!(
                    b[1].iter().sum::<f64>().abs() < 1e-9,
                    "derivatives of a constant"
                );
                assert!(b[2].iter().sum::<f64>().abs() < 1e-7);
                assert!(b[0].iter().all(|w| *w >= -1e-15));
            }
            let cp = sample_cp(n);
            assert_eq!(sp.eval(&cp, 0.0)[0], cp[0]);
            let end = sp.eval(&cp, 1.0)[0];
            for j in 0..N_JOINTS {
                assert!((end[j] - cp[n - 1][j]).abs() < 1e-12);
            }
            // clamped: q'(0) is along P1 - P0
            let d0 = sp.eval(&cp, 0.0)[1];
            let c0 = sp.velocity_rows()[0].1;
            for j in 0..N_JOINTS {
                assert!((d0[j] - c0 * (cp[1][j] - cp[0][j])).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let sp = Spline::new(9);
        let cp = sample_cp(9);
        let h = 1e-6;
        for i in 1..100 {
            let s = i as f64 / 100.0 + 0.0013;
            let [q, d1, d2] = sp.eval(&cp, s);
            let qp = sp.eval(&cp, s + h);
            let qm = sp.eval(&cp, s - h);
            for j in 0..N_JOINTS {
                let fd1 = (qp[0][j] - qm[0][j]) / (2.0 * h);
                let fd2 = (qp[0][j] - 2.0 * q[j] + qm[0][j]) / (h * h);
                assert!(
                    (fd1 - d1[j]).abs() < 1e-6,
                    "s {s} j {j}: {fd1} vs {}",
                    d1[j]
                );
                assert!(
                    (fd2 - d2[j]).abs() < 1e-3,
                    "s {s} j {j}: {fd2} vs {}",
                    d2[j]
                );
                let fdd = (qp[1][j] - qm[1][j]) / (2.0 * h);
                assert!((fdd - d2[j]).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn derivative_control_points_bound_the_derivatives() {
        let sp = Spline::new(8);
        let cp = sample_cp(8);
        for j in 0..N_JOINTS {
            let vmax = sp
                .velocity_rows()
                .iter()
                .map(|(k, c)| (c * (cp[k + 1][j] - cp[*k][j])).abs())
                .fold(0.0, f64::max);
            let amax = sp
                .acceleration_rows()
                .iter()
                .map(|row| row.iter().map(|(k, w)| w * cp[*k][j]).sum::<f64>().abs())
                .fold(0.0, f64::max);
            for i in 0..=1000 {
                let [_, d1, d2] = sp.eval(&cp, i as f64 / 1000.0);
                assert!(d1[j].abs() <= vmax + 1e-9);
                assert!(d2[j].abs() <= amax + 1e-6);
            }
        }
    }
}
