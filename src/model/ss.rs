//! Continuous-time state-space systems ẋ = A x + B u, y = C x + D u, and their conversion
//! to and from transfer functions.

use super::{poly, ModelError, TransferFunction};
use faer::Mat;

/// A continuous-time linear system with `n` states, `m` inputs and `p` outputs.
#[derive(Debug, Clone)]
pub struct StateSpace {
    pub a: Mat<f64>,
    pub b: Mat<f64>,
    pub c: Mat<f64>,
    pub d: Mat<f64>,
}

impl StateSpace {
    /// Checks that A is n×n, B n×m, C p×n, D p×m and that every entry is finite.
    pub fn new(a: Mat<f64>, b: Mat<f64>, c: Mat<f64>, d: Mat<f64>) -> Result<Self, ModelError> {
        let n = a.nrows();
        let ok = a.ncols() == n
            && b.nrows() == n
            && c.ncols() == n
            && d.nrows() == c.nrows()
            && d.ncols() == b.ncols();
        if !ok {
            return Err(ModelError::Dimension(format!(
                "A {}x{}, B {}x{}, C {}x{}, D {}x{}",
                a.nrows(),
                a.ncols(),
                b.nrows(),
                b.ncols(),
                c.nrows(),
                c.ncols(),
                d.nrows(),
                d.ncols()
            )));
        }
        for (which, m) in [("A", &a), ("B", &b), ("C", &c), ("D", &d)] {
            if let Some(v) = find_non_finite(m) {
                return Err(ModelError::NonFinite { which, value: v });
            }
        }
        Ok(Self { a, b, c, d })
    }

    /// From row-major nested vectors, the JSON shape.
    pub fn from_rows(
        a: &[Vec<f64>],
        b: &[Vec<f64>],
        c: &[Vec<f64>],
        d: &[Vec<f64>],
    ) -> Result<Self, ModelError> {
        Self::new(
            mat_from_rows(a)?,
            mat_from_rows(b)?,
            mat_from_rows(c)?,
            mat_from_rows(d)?,
        )
    }

    pub fn states(&self) -> usize {
        self.a.nrows()
    }
    pub fn inputs(&self) -> usize {
        self.b.ncols()
    }
    pub fn outputs(&self) -> usize {
        self.c.nrows()
    }

    /// The controllable canonical realisation of a (delay-free part of a) transfer function.
    pub fn from_tf(g: &TransferFunction) -> Self {
        let den = g.den();
        let n = den.len() - 1;
        // Pad the numerator to n + 1 coefficients; D is its leading one (G proper).
        let mut num = vec![0.0; n + 1 - g.num().len()];
        num.extend_from_slice(g.num());
        let d0 = num[0];
        let a = Mat::<f64>::from_fn(n, n, |i, j| {
            if i == 0 {
                -den[j + 1]
            } else if i == j + 1 {
                1.0
            } else {
                0.0
            }
        });
        let b = Mat::<f64>::from_fn(n, 1, |i, _| if i == 0 { 1.0 } else { 0.0 });
        // Strictly proper remainder: num − d0·den.
        let c = Mat::<f64>::from_fn(1, n, |_, j| num[j + 1] - d0 * den[j + 1]);
        let d = Mat::<f64>::from_fn(1, 1, |_, _| d0);
        Self { a, b, c, d }
    }

    /// The transfer function from input `input` to output `output`, with pole-zero pairs that
    /// cancel (uncontrollable or unobservable modes) removed.
    ///
    /// Uses the matrix determinant lemma, c·adj(sI − A)·b = det(sI − A + b c) − det(sI − A),
    /// with both characteristic polynomials by Faddeev–LeVerrier, so the s^k factors of the
    /// quadrotor's integrator chains come out exactly.
    pub fn tf(&self, input: usize, output: usize) -> Result<TransferFunction, ModelError> {
        if input >= self.inputs() || output >= self.outputs() {
            return Err(ModelError::Dimension(format!(
                "input {input} / output {output} of a {}-input {}-output system",
                self.inputs(),
                self.outputs()
            )));
        }
        let n = self.states();
        let bc = Mat::<f64>::from_fn(n, n, |i, j| self.b[(i, input)] * self.c[(output, j)]);
        let open = poly::characteristic(&self.a);
        let shifted = poly::characteristic(&(&self.a - &bc));
        let mut num = vec![0.0; n + 1];
        for k in 0..=n {
            num[k] = shifted[k] - open[k] + self.d[(output, input)] * open[k];
        }
        let g = TransferFunction::new(strip_rounding(&num), open)?;
        cancel_origin(&g)?.minreal(1e-8)
    }
}

/// Coefficients below 1e-13 of the largest are rounding of the subtraction in `tf`.
fn strip_rounding(p: &[f64]) -> Vec<f64> {
    let big = p.iter().fold(0.0_f64, |m, c| m.max(c.abs()));
    p.iter()
        .map(|&c| if c.abs() <= 1e-13 * big { 0.0 } else { c })
        .collect()
}

/// Cancels common factors of s exactly (both polynomials ending in zeros).
fn cancel_origin(g: &TransferFunction) -> Result<TransferFunction, ModelError> {
    let tz = |p: &[f64]| p.iter().rev().take_while(|&&c| c == 0.0).count();
    if g.num().iter().all(|&c| c == 0.0) {
        return Ok(g.clone());
    }
    let k = tz(g.num()).min(tz(g.den()));
    let num = g.num()[..g.num().len() - k].to_vec();
    let den = g.den()[..g.den().len() - k].to_vec();
    TransferFunction::with_delay(num, den, g.delay())
}

fn find_non_finite(m: &Mat<f64>) -> Option<f64> {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            if !m[(i, j)].is_finite() {
                return Some(m[(i, j)]);
            }
        }
    }
    None
}

/// A matrix from row-major nested vectors; every row must have the same length.
pub fn mat_from_rows(rows: &[Vec<f64>]) -> Result<Mat<f64>, ModelError> {
    let ncols = rows.first().map_or(0, |r| r.len());
    if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != ncols) {
        return Err(ModelError::Dimension(format!(
            "row {i} has {} entries, expected {ncols}",
            r.len()
        )));
    }
    Ok(Mat::from_fn(rows.len(), ncols, |i, j| rows[i][j]))
}

/// Row-major nested vectors, the JSON shape.
pub fn mat_to_rows(m: &Mat<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transfer_function_round_trips_through_state_space() {
        let g =
            TransferFunction::new(vec![2.0, 3.0, 5.0], vec![1.0, 4.0, 6.0, 8.0]).expect("valid");
        let back = StateSpace::from_tf(&g).tf(0, 0).expect("siso");
        for (a, b) in back.num().iter().zip(g.num()) {
            assert!((a - b).abs() < 1e-10, "{back:?}");
        }
        for (a, b) in back.den().iter().zip(g.den()) {
            assert!((a - b).abs() < 1e-10, "{back:?}");
        }
    }

    #[test]
    fn biproper_transfer_function_keeps_its_feedthrough() {
        let g = TransferFunction::new(vec![1.0, 3.0], vec![1.0, 1.0]).expect("valid");
        let ss = StateSpace::from_tf(&g);
        assert_eq!(ss.d[(0, 0)], 1.0);
        let back = ss.tf(0, 0).expect("siso");
        assert!((back.num()[1] - 3.0).abs() < 1e-12);
    }

    #[test]
    fn unobservable_mode_cancels() {
        // Two decoupled integrators, only the first one observed: 1/s.
        let ss = StateSpace::from_rows(
            &[vec![0.0, 0.0], vec![0.0, -2.0]],
            &[vec![1.0], vec![1.0]],
            &[vec![1.0, 0.0]],
            &[vec![0.0]],
        )
        .expect("valid");
        let g = ss.tf(0, 0).expect("siso");
        assert_eq!(g.den(), &[1.0, 0.0]);
        assert_eq!(g.num(), &[1.0]);
    }

    #[test]
    fn wrong_shapes_are_refused() {
        let r = StateSpace::from_rows(
            &[vec![0.0]],
            &[vec![1.0, 2.0]],
            &[vec![1.0, 1.0]],
            &[vec![0.0]],
        );
        assert!(matches!(r, Err(ModelError::Dimension(_))));
    }
}
