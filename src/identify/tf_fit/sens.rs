//! The output errors of a transfer-function fit and their exact Jacobian, in one pass over a
//! uniform grid (forward sensitivities).
//!
//! In the realisation of [`StateSpace::from_tf`](crate::model::StateSpace::from_tf) (A's first
//! row −a₁ … −aₙ and ones below the diagonal, B = e₀, Cᵢ = b̃ᵢ₊₁ − b̃₀·aᵢ₊₁, D = b̃₀, with b̃ the
//! numerator padded to n + 1 coefficients), only A depends on the denominator:
//! ∂A/∂aⱼ = −e₀e_{j−1}ᵀ. The state's derivative Sⱼ = ∂x/∂aⱼ therefore obeys
//! Ṡⱼ = A·Sⱼ − e₀·x_{j−1} from Sⱼ(0) = 0 (the initial state does not depend on aⱼ), and with x
//! it is one larger linear system driven by the same held, delayed input. Its exact ZOH
//! discretisation (one exponential of the augmented matrix per step length, as for the model
//! alone) gives the derivative of the exactly discretised output, with no step size and no
//! truncation error:
//! - ∂ŷ/∂aⱼ = C·Sⱼ + (∂C/∂aⱼ)·x, where ∂C/∂aⱼ = −b̃₀·e_{j−1}ᵀ (plus e_{n−1}ᵀ for aₙ when the
//!   numerator is tied to it, the unit-DC-gain structure);
//! - ∂ŷ/∂b̃ᵢ = x_{i−1} for i ≥ 1, and ∂ŷ/∂b̃₀ = u − Σᵢ aᵢ₊₁·xᵢ;
//! - ∂ŷ/∂x₀ = C·Φᵏ (Φ the one-step transition), ∂ŷ/∂y₀ = 1;
//! - ∂ŷ/∂T = −C·ẋ = −C·(A·x + B·u): the delay moves the response along the time axis. Where the
//!   delay is a whole number of samples the input switches at the sample itself, and u there is
//!   the mean of the two levels (what a central difference sees); a biproper model's jump D·Δu
//!   at a switch has no derivative and is left out.
//!
//! One simulation of n·(n + 1) states replaces the 2·p simulations of n states of central
//! differences. The residuals come from the same recursion (with n states when the Jacobian is
//! not asked for), so residuals and Jacobian always belong to one model. `tests` checks the
//! Jacobian against central differences of the general simulation.

use super::OutputError;
use crate::identify::{DelayOption, InitialCondition};
use crate::simulate::{uniform_step, HeldStep};
use faer::Mat;

/// The model of θ in the realisation's terms.
struct Coefficients {
    /// a₁ … aₙ.
    a: Vec<f64>,
    /// b̃₀ … b̃ₙ: the numerator padded to n + 1 coefficients.
    num: Vec<f64>,
    delay: f64,
}

impl Coefficients {
    fn of(p: &OutputError, th: &[f64]) -> Self {
        let l = p.layout;
        let n = l.na;
        let a = th[l.nb..l.nb + n].to_vec();
        let mut num = vec![0.0; n + 1];
        if p.structure.unit_dc_gain {
            num[n] = a[n - 1];
        } else {
            num[n + 1 - l.nb..].copy_from_slice(&th[..l.nb]);
        }
        let delay = match p.structure.delay {
            DelayOption::Estimate => l.delay.map_or(0.0, |d| th[d]),
            DelayOption::None => 0.0,
            DelayOption::Fixed(t) => t,
        };
        Self { a, num, delay }
    }
}

/// The augmented system's update z[k+1] = Φ·z[k] + γ₁·v[k] + γ₂·v[k+1] for z = [x, S₁, …, S_q]
/// (q = N sensitivity blocks, or none), in blocks: Φ is block lower triangular, with the
/// model's own Φ₀₀ on its diagonal and the blocks Lⱼ, through which Sⱼ reads x, in its first
/// block column.
struct Blocks<const N: usize> {
    held: HeldStep,
    phi: [[f64; N]; N],
    l: [[[f64; N]; N]; N],
    g1: [[f64; N]; N],
    g2: [[f64; N]; N],
    gx1: [f64; N],
    gx2: [f64; N],
}

impl<const N: usize> Blocks<N> {
    fn new(co: &Coefficients, sensitivities: bool, dt: f64, samples: usize) -> Self {
        let q = if sensitivities { N } else { 0 };
        let width = N * (1 + q);
        let mut a = vec![0.0; width * width];
        for block in 0..=q {
            let o = block * N;
            for j in 0..N {
                a[o * width + o + j] = -co.a[j];
            }
            for i in 1..N {
                a[(o + i) * width + o + i - 1] = 1.0;
            }
            if block > 0 {
                // Ṡⱼ = A·Sⱼ − e₀·x_{j−1}: block j's first row reads x_{j−1}.
                a[o * width + block - 1] = -1.0;
            }
        }
        let mut b = vec![0.0; width];
        b[0] = 1.0;
        let held = HeldStep::new(width, &a, &b, dt, co.delay, samples);
        let at = |r: usize, c: usize| held.phi[r * width + c];
        let mut l = [[[0.0; N]; N]; N];
        let (mut g1, mut g2) = ([[0.0; N]; N], [[0.0; N]; N]);
        for j in 0..q {
            let o = (j + 1) * N;
            l[j] = std::array::from_fn(|i| std::array::from_fn(|m| at(o + i, m)));
            g1[j] = std::array::from_fn(|i| held.g1[o + i]);
            g2[j] = std::array::from_fn(|i| held.g2[o + i]);
        }
        Self {
            phi: std::array::from_fn(|i| std::array::from_fn(|j| at(i, j))),
            l,
            g1,
            g2,
            gx1: std::array::from_fn(|i| held.g1[i]),
            gx2: std::array::from_fn(|i| held.g2[i]),
            held,
        }
    }
}

fn dot<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    (0..N).map(|i| a[i] * b[i]).sum()
}

/// m·x + g₁·u₁ + g₂·u₂.
fn update<const N: usize>(
    m: &[[f64; N]; N],
    x: &[f64; N],
    g1: &[f64; N],
    g2: &[f64; N],
    u1: f64,
    u2: f64,
) -> [f64; N] {
    std::array::from_fn(|i| dot(&m[i], x) + g1[i] * u1 + g2[i] * u2)
}

/// The weighted output errors of every experiment at θ into `out` and, when `jac` is given,
/// their Jacobian into it (every entry written). `None` when an experiment's grid is not
/// uniform (the caller then simulates the general way); `Some(false)` when θ gives no stable
/// model or a non-finite output.
pub(super) fn residuals(
    p: &OutputError,
    th: &[f64],
    out: &mut [f64],
    jac: Option<&mut Mat<f64>>,
) -> Option<bool> {
    recursion(p, th, out, jac, None)
}

/// The weighted output errors at θ and, with the initial states free, their derivatives in
/// each experiment's initial state alone (the columns wₖ·C·Φᵏ, experiment e's in columns
/// e·n … e·n + n − 1 and zero outside its rows): the output is linear in x₀, so these give the
/// least-squares initial states from one pass. `None` as for [`residuals`].
pub(super) fn initial_state_columns(
    p: &OutputError,
    th: &[f64],
    out: &mut [f64],
    columns: &mut Mat<f64>,
) -> Option<bool> {
    recursion(p, th, out, None, Some(columns))
}

/// One pass: the residuals, and the Jacobian or the initial-state columns when asked (one of
/// them at most).
fn recursion(
    p: &OutputError,
    th: &[f64],
    out: &mut [f64],
    jac: Option<&mut Mat<f64>>,
    columns: Option<&mut Mat<f64>>,
) -> Option<bool> {
    let steps: Vec<f64> = p
        .exps
        .iter()
        .map(|e| uniform_step(&e.time))
        .collect::<Option<_>>()?;
    if p.model(th).is_none() {
        return Some(false);
    }
    let co = Coefficients::of(p, th);
    // The state size known at compile time: the fits allow up to 8 poles.
    match co.a.len() {
        1 => Some(run::<1>(p, th, &co, &steps, out, jac, columns)),
        2 => Some(run::<2>(p, th, &co, &steps, out, jac, columns)),
        3 => Some(run::<3>(p, th, &co, &steps, out, jac, columns)),
        4 => Some(run::<4>(p, th, &co, &steps, out, jac, columns)),
        5 => Some(run::<5>(p, th, &co, &steps, out, jac, columns)),
        6 => Some(run::<6>(p, th, &co, &steps, out, jac, columns)),
        7 => Some(run::<7>(p, th, &co, &steps, out, jac, columns)),
        8 => Some(run::<8>(p, th, &co, &steps, out, jac, columns)),
        _ => None,
    }
}

fn run<const N: usize>(
    p: &OutputError,
    th: &[f64],
    co: &Coefficients,
    steps: &[f64],
    out: &mut [f64],
    jac: Option<&mut Mat<f64>>,
    mut columns: Option<&mut Mat<f64>>,
) -> bool {
    let l = p.layout;
    let want = jac.is_some();
    let c: [f64; N] = std::array::from_fn(|i| co.num[i + 1] - co.num[0] * co.a[i]);
    let a: [f64; N] = std::array::from_fn(|i| co.a[i]);
    let d0 = co.num[0];
    let rest = !matches!(
        p.structure.initial,
        InitialCondition::Zero | InitialCondition::Estimate
    );
    let estimate = p.structure.initial == InitialCondition::Estimate;
    let unit_dc = p.structure.unit_dc_gain;
    if let Some(cols) = columns.as_deref_mut() {
        if !estimate {
            return false;
        }
        cols.fill(0.0);
    }
    let mut jac = jac;
    let mut row = 0;
    for (e, (exp, &dt)) in p.exps.iter().zip(steps).enumerate() {
        let len = exp.time.len();
        let m = Blocks::<N>::new(co, want, dt, len);
        let u0 = if rest { exp.input[0] } else { 0.0 };
        let y0 = if rest { th[l.offsets + e] } else { 0.0 };
        let v = m.held.delayed(exp.input.iter().map(|u| u - u0));
        let x0_at = l.offsets + e * l.per_exp;
        let mut x = [0.0; N];
        if estimate {
            x.copy_from_slice(&th[x0_at..x0_at + N]);
        }
        // A·x₀, for the part of ẋ that does not move with the delay.
        let ax0: [f64; N] = std::array::from_fn(|i| if i == 0 { -dot(&a, &x) } else { x[i - 1] });
        let mut s = [[0.0; N]; N];
        // C·Φᵏ: ∂ŷ/∂x₀ at sample k.
        let mut c_phi = c;
        for k in 0..len {
            let (u1, u2) = (v[k], v[k + 1]);
            let now = m.held.now(&v, k);
            let yhat = y0 + dot(&c, &x) + d0 * now;
            let w = exp.weight[k];
            if w > 0.0 {
                out[row] = w * (yhat - exp.output[k]);
                if let Some(jac) = jac.as_deref_mut() {
                    let mut put =
                        |col: usize, value: f64| jac.col_as_slice_mut(col)[row] = w * value;
                    for col in 0..l.nb {
                        let i = N + 1 - l.nb + col;
                        put(col, if i >= 1 { x[i - 1] } else { now - dot(&a, &x) });
                    }
                    for j in 1..=N {
                        let mut d = dot(&c, &s[j - 1]) - d0 * x[j - 1];
                        if unit_dc && j == N {
                            d += x[N - 1];
                        }
                        put(l.nb + j - 1, d);
                    }
                    if let Some(col) = l.delay {
                        let u = if m.held.frac > 0.0 {
                            u1
                        } else {
                            0.5 * (u1 + u2)
                        };
                        // ẋ₀ = −Σ aⱼ x_{j−1} + u, ẋᵢ = x_{i−1}.
                        let mut ydot = c[0] * (u - dot(&a, &x));
                        ydot += (1..N).map(|i| c[i] * x[i - 1]).sum::<f64>();
                        if estimate {
                            // The free response from x₀ does not move with the delay:
                            // C·A·Φᵏ·x₀ = C·Φᵏ·(A·x₀) comes off.
                            ydot -= dot(&c_phi, &ax0);
                        }
                        put(col, -ydot);
                    }
                    if rest {
                        put(l.offsets + e, 1.0);
                    } else if estimate {
                        for i in 0..N {
                            put(x0_at + i, c_phi[i]);
                        }
                    }
                }
                if let Some(cols) = columns.as_deref_mut() {
                    for (i, v) in c_phi.iter().enumerate() {
                        cols.col_as_slice_mut(e * N + i)[row] = w * v;
                    }
                }
                row += 1;
            }
            if estimate && (want || columns.is_some()) {
                c_phi = std::array::from_fn(|i| (0..N).map(|r| c_phi[r] * m.phi[r][i]).sum());
            }
            if want {
                for j in 0..N {
                    let next = update(&m.phi, &s[j], &m.g1[j], &m.g2[j], u1, u2);
                    s[j] = std::array::from_fn(|i| next[i] + dot(&m.l[j][i], &x));
                }
            }
            x = update(&m.phi, &x, &m.gx1, &m.gx2, u1, u2);
        }
    }
    let finite = |v: &[f64]| v.iter().all(|v| v.is_finite());
    finite(out)
        && jac.is_none_or(|j| (0..l.len()).all(|c| finite(j.col_as_slice(c))))
        && columns.is_none_or(|m| (0..m.ncols()).all(|c| finite(m.col_as_slice(c))))
}

#[cfg(test)]
mod tests {
    use super::super::{Layout, OutputError, Structure};
    use crate::identify::lm;
    use crate::identify::{DelayOption, Experiment, InitialCondition};
    use crate::simulate::time_grid;
    use faer::Mat;

    /// A record with a few steps and a ramp, so every coefficient and the delay are excited.
    fn experiment(dt: f64, seed: u64) -> Experiment {
        let time = time_grid(6.0, dt);
        let input: Vec<f64> = time
            .iter()
            .map(|&t| {
                let step = if t > 0.5 { 1.0 } else { 0.0 } - if t > 3.0 { 1.5 } else { 0.0 };
                step + 0.1 * (seed as f64 + 1.0) * (1.3 * t).sin()
            })
            .collect();
        let output = time.iter().map(|&t| 0.3 * t.cos()).collect();
        let weight = time
            .iter()
            .enumerate()
            .map(|(k, _)| {
                if k % 7 == 3 {
                    0.0
                } else {
                    1.0 + 0.1 * (k % 3) as f64
                }
            })
            .collect();
        Experiment {
            time,
            input,
            output,
            weight,
        }
    }

    /// θ for a structure: b, a (poles at −1, −1.5, … so the model is stable), T, initial part.
    fn theta(l: &Layout) -> Vec<f64> {
        let mut den = vec![1.0];
        for k in 0..l.na {
            den = crate::model::poly::mul(&den, &[1.0, 1.0 + 0.5 * k as f64]);
        }
        let mut th: Vec<f64> = (0..l.nb).map(|i| 0.7 + 0.3 * i as f64).collect();
        th.extend_from_slice(&den[1..]);
        if l.delay.is_some() {
            th.push(0.137);
        }
        let per = l.len() - th.len();
        th.extend((0..per).map(|i| 0.2 - 0.15 * i as f64));
        th
    }

    /// Central differences of the general simulation (simulate_ss through the problem's own
    /// fallback), against the analytic Jacobian, over every structure the fits use.
    #[test]
    fn the_sensitivity_jacobian_matches_central_differences_of_the_simulation() {
        let exps = [experiment(0.05, 0), experiment(0.05, 1)];
        let mut checked = 0;
        // Every pole-zero count to 4, then (each state size has its own compiled recursion)
        // none and as many zeros as poles up to the fits' limit of 8.
        for poles in 1..=8 {
            let zeros: Vec<usize> = match poles {
                1..=4 => (0..=poles).collect(),
                _ => vec![0, poles],
            };
            for zeros in zeros {
                for delay in [
                    DelayOption::None,
                    DelayOption::Estimate,
                    DelayOption::Fixed(0.1),
                ] {
                    for initial in [
                        InitialCondition::Rest,
                        InitialCondition::Zero,
                        InitialCondition::Estimate,
                    ] {
                        for unit_dc_gain in [false, true] {
                            if unit_dc_gain && zeros > 0 {
                                continue;
                            }
                            let s = Structure {
                                unit_dc_gain,
                                ..Structure::for_tests(poles, zeros, delay, initial)
                            };
                            let p = OutputError::for_tests(&exps, s);
                            let layout = p.layout;
                            let th = theta(&layout);
                            // The general simulation is the reference: both are exact ZOH,
                            // so the residuals agree to rounding.
                            let general = |th: &[f64], out: &mut [f64]| p.eval_general(th, out);
                            lm::assert_jacobian_matches_differences(
                                &p,
                                &general,
                                &th,
                                1e-11,
                                &format!("{s:?}"),
                            );
                            checked += 1;
                        }
                    }
                }
            }
        }
        // (2 + 3 + 4 + 5 + 4·2) pole-zero pairs and 8 unit-gain ones, × 3 delays × 3 starts.
        assert_eq!(checked, (22 + 8) * 3 * 3);
    }

    /// The initial-state pass gives the residuals of the full pass and, as its columns, the
    /// full Jacobian's initial-state columns (the same recursion: equal to rounding, 1e-12 on
    /// entries of order 1); the least-squares states from them are those of the general
    /// simulations on the same rows, weighted alike (1e-9: two routes through a 2·n-column
    /// normal-equation solve of condition under 1e4).
    #[test]
    fn the_initial_state_columns_are_the_jacobian_s_and_give_the_least_squares_states() {
        let exps = [experiment(0.05, 0), experiment(0.05, 1)];
        for (poles, zeros, delay) in [
            (1, 0, DelayOption::None),
            (2, 0, DelayOption::Estimate),
            (2, 1, DelayOption::Fixed(0.1)),
            (4, 2, DelayOption::Estimate),
        ] {
            let s = Structure::for_tests(poles, zeros, delay, InitialCondition::Estimate);
            let p = OutputError::for_tests(&exps, s);
            let layout = p.layout;
            let th = theta(&layout);
            let n = crate::identify::lm::Residuals::len(&p);
            let (mut r_full, mut r_cols) = (vec![0.0; n], vec![0.0; n]);
            let mut jac = Mat::zeros(n, layout.len());
            let mut cols = Mat::zeros(n, poles * exps.len());
            assert_eq!(
                super::residuals(&p, &th, &mut r_full, Some(&mut jac)),
                Some(true)
            );
            assert_eq!(
                super::initial_state_columns(&p, &th, &mut r_cols, &mut cols),
                Some(true)
            );
            for k in 0..n {
                assert!((r_full[k] - r_cols[k]).abs() < 1e-12, "{s:?} row {k}");
                for c in 0..cols.ncols() {
                    let j = jac[(k, layout.offsets + c)];
                    assert!((cols[(k, c)] - j).abs() < 1e-12, "{s:?} ({k}, {c})");
                }
            }
            // The general route: each experiment's free responses from unit states, weighted
            // as the fit weighs its rows.
            let mut fast = th.clone();
            p.fit_initial_states(&mut fast);
            let g = p.model(&th).expect("stable");
            let ss = crate::model::StateSpace::from_tf(&g);
            for (e, exp) in exps.iter().enumerate() {
                let sim = |u: &[f64], x0: Option<&[f64]>, delay: f64| {
                    crate::simulate::simulate_ss(&ss, &exp.time, u, delay, x0).expect("simulates")
                };
                let forced = sim(&exp.input, None, g.delay());
                let zeros = vec![0.0; exp.time.len()];
                let basis: Vec<Vec<f64>> = (0..poles)
                    .map(|i| {
                        let mut x0 = vec![0.0; poles];
                        x0[i] = 1.0;
                        sim(&zeros, Some(&x0), 0.0)
                    })
                    .collect();
                let rows: Vec<usize> = (0..exp.time.len())
                    .filter(|&k| exp.weight[k] > 0.0)
                    .collect();
                let a = Mat::from_fn(rows.len(), poles, |r, c| {
                    exp.weight[rows[r]] * basis[c][rows[r]]
                });
                let b: Vec<f64> = rows
                    .iter()
                    .map(|&k| exp.weight[k] * (exp.output[k] - forced[k]))
                    .collect();
                let inf = vec![f64::INFINITY; poles];
                let ninf = vec![f64::NEG_INFINITY; poles];
                let x = crate::identify::qp::bounded_least_squares(&a, &b, &ninf, &inf, &[])
                    .expect("solves");
                for i in 0..poles {
                    let got = fast[layout.offsets + e * poles + i];
                    assert!(
                        (got - x[i]).abs() < 1e-9 * (1.0 + x[i].abs()),
                        "{s:?} e{e} x{i}: {got} vs {}",
                        x[i]
                    );
                }
            }
        }
    }
}
