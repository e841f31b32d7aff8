//! The Padé approximant of a delay, e^(−sT) as a rational function (what a delay inside a loop
//! becomes so that the loop can be written as one transfer function).

use super::ModelError;

/// The [n/n] Padé approximant of e^(−sT), as MATLAB's `pade(T, n)` returns it: numerator and
/// monic denominator in descending powers of s.
///
/// e^(−sT) ≈ Σ c_k (−sT)^k / Σ c_k (sT)^k with c_k = (2n−k)! n! / ((2n)! k! (n−k)!).
pub fn pade(delay: f64, n: usize) -> Result<(Vec<f64>, Vec<f64>), ModelError> {
    if !(delay.is_finite() && delay >= 0.0) {
        return Err(ModelError::InvalidParameter {
            name: "delay",
            requirement: "finite and >= 0 s",
            value: delay,
        });
    }
    if n == 0 || n > 20 {
        return Err(ModelError::InvalidParameter {
            name: "pade order",
            requirement: "between 1 and 20",
            value: n as f64,
        });
    }
    if delay == 0.0 {
        return Ok((vec![1.0], vec![1.0]));
    }
    let mut c = vec![1.0];
    for k in 0..n {
        let next = c[k] * (n - k) as f64 / (((2 * n - k) * (k + 1)) as f64);
        c.push(next);
    }
    // Descending powers: coefficient of s^k sits at index n − k.
    let lead = c[n] * delay.powi(n as i32);
    let num = (0..=n)
        .rev()
        .map(|k| c[k] * (-delay).powi(k as i32) / lead)
        .collect();
    let den = (0..=n)
        .rev()
        .map(|k| c[k] * delay.powi(k as i32) / lead)
        .collect();
    Ok((num, den))
}
