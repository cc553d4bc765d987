//! The optimiser's surrogate (`[search] method = "bayes"`): a Gaussian process over the
//! candidates thrown so far, in the box's [0, 1] coordinates, and the expected improvement
//! it predicts for a new point (Jones, Schonlau & Welch 1998, "Efficient global optimization
//! of expensive black-box functions").
//!
//! Written here, on nalgebra's Cholesky, rather than taken from a crate: the one maintained
//! Gaussian-process crate (friedrich) brings a second nalgebra and fits hyperparameters by
//! gradient descent, while this needs only a fixed squared-exponential kernel over a few
//! hundred points, its length scale chosen from the problem (the narrow regions of many
//! skips), about sixty lines.

use nalgebra::{DMatrix, DVector};

/// A Gaussian process with a squared-exponential kernel of length `length`, unit prior
/// variance and `noise` variance, over scores standardised to mean 0 and variance 1.
pub struct Process {
    points: Vec<Vec<f64>>,
    length: f64,
    /// The Cholesky factor of K + noise I.
    l: DMatrix<f64>,
    /// (K + noise I)^-1 y, y standardised.
    alpha: DVector<f64>,
    mean: f64,
    scale: f64,
}

fn kernel(a: &[f64], b: &[f64], length: f64) -> f64 {
    let d2: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    (-0.5 * d2 / (length * length)).exp()
}

impl Process {
    /// Fits the process to `points` and their `scores` (`None` when the points are fewer
    /// than two or the factorisation fails).
    pub fn fit(points: &[Vec<f64>], scores: &[f64], length: f64, noise: f64) -> Option<Process> {
        let n = points.len();
        if n < 2 || scores.len() != n {
            return None;
        }
        let mean = scores.iter().sum::<f64>() / n as f64;
        let var = scores.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / n as f64;
        let scale = var.sqrt().max(1e-9);
        let y = DVector::from_iterator(n, scores.iter().map(|s| (s - mean) / scale));
        let k = DMatrix::from_fn(n, n, |i, j| {
            kernel(&points[i], &points[j], length) + if i == j { noise } else { 0.0 }
        });
        let chol = k.cholesky()?;
        let alpha = chol.solve(&y);
        Some(Process {
            points: points.to_vec(),
            length,
            l: chol.l(),
            alpha,
            mean,
            scale,
        })
    }

    /// The predicted score and its standard deviation at `x`.
    pub fn predict(&self, x: &[f64]) -> (f64, f64) {
        let ks = DVector::from_iterator(
            self.points.len(),
            self.points.iter().map(|p| kernel(p, x, self.length)),
        );
        let mu = ks.dot(&self.alpha);
        let v = self
            .l
            .solve_lower_triangular(&ks)
            .unwrap_or_else(|| DVector::zeros(ks.len()));
        let var = (1.0 - v.dot(&v)).max(0.0);
        (self.mean + self.scale * mu, self.scale * var.sqrt())
    }

    /// The expected improvement over `best` at `x` (higher scores are better).
    pub fn expected_improvement(&self, x: &[f64], best: f64) -> f64 {
        let (mu, sd) = self.predict(x);
        if sd <= 1e-12 {
            return (mu - best).max(0.0);
        }
        let z = (mu - best) / sd;
        (mu - best) * normal_cdf(z) + sd * normal_pdf(z)
    }
}

fn normal_pdf(z: f64) -> f64 {
    (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

fn normal_cdf(z: f64) -> f64 {
    0.5 * (1.0 + statrs::function::erf::erf(z / std::f64::consts::SQRT_2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_process_passes_through_its_points_and_is_unsure_away_from_them() {
        let points: Vec<Vec<f64>> = (0..6).map(|i| vec![i as f64 / 5.0]).collect();
        let scores: Vec<f64> = points.iter().map(|p| (6.0 * p[0]).sin()).collect();
        let gp = Process::fit(&points, &scores, 0.2, 1e-10).expect("fits");
        for (p, s) in points.iter().zip(&scores) {
            let (mu, sd) = gp.predict(p);
            assert!((mu - s).abs() < 1e-6, "{mu} vs {s}");
            assert!(sd < 1e-3);
        }
        // between two points: the sine's value within 5 % of its range, with some doubt
        let (mu, sd) = gp.predict(&[0.5]);
        assert!((mu - 3.0f64.sin()).abs() < 0.1, "{mu}");
        assert!(sd > 1e-3);
        // far outside: back to the prior mean, fully unsure
        let (mu, sd) = gp.predict(&[5.0]);
        let mean = scores.iter().sum::<f64>() / 6.0;
        assert!((mu - mean).abs() < 1e-9);
        let var = scores.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / 6.0;
        assert!((sd - var.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn expected_improvement_is_highest_where_the_process_expects_more() {
        let points = vec![vec![0.0], vec![0.5], vec![1.0]];
        let scores = vec![0.0, 1.0, 0.0];
        let gp = Process::fit(&points, &scores, 0.2, 1e-8).expect("fits");
        // at a point already thrown, with the best score: nothing to gain but the noise's
        // (sd there ~ sqrt(1e-8) of the scores' deviation, EI ~ sd / sqrt(2 pi))
        assert!(gp.expected_improvement(&[0.5], 1.0) < 1e-4);
        assert!(gp.expected_improvement(&[0.5], 1.0) < gp.expected_improvement(&[0.3], 1.0));
        // the Phi/phi identity at mu = best: EI = sd / sqrt(2 pi)
        let (mu, sd) = gp.predict(&[0.3]);
        let ei = gp.expected_improvement(&[0.3], mu);
        assert!((ei - sd / (2.0 * std::f64::consts::PI).sqrt()).abs() < 1e-12);
    }
}
