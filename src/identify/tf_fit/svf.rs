//! The first estimate: equation error on state-variable-filtered signals, a bounded linear
//! least-squares problem in Clarabel, over a grid of filter bandwidths and delays.

use super::*;

/// The best of the state-variable-filter least-squares estimates over a grid of filter
/// bandwidths and (when estimated) delays, judged by the output error they give.
pub(super) fn initial_estimate(p: &OutputError) -> Vec<f64> {
    let dt = p.exps[0].sample_time();
    let nyquist = std::f64::consts::PI / dt;
    let delays: Vec<f64> = match p.structure.delay {
        DelayOption::Estimate => (0..=10)
            .map(|k| k as f64 * max_delay(p.exps).min(0.5) / 10.0)
            .collect(),
        DelayOption::None => vec![0.0],
        DelayOption::Fixed(t) => vec![t],
    };
    let mut r = vec![0.0; p.len()];
    let mut score = |theta: Option<Vec<f64>>| -> Option<(f64, Vec<f64>)> {
        let theta = theta?;
        p.eval(&theta, &mut r)
            .then(|| (r.iter().map(|v| v * v).sum(), theta))
    };
    let better = |a: Option<(f64, Vec<f64>)>, b: Option<(f64, Vec<f64>)>| match (a, b) {
        (Some(a), Some(b)) => Some(if b.0 < a.0 { b } else { a }),
        (a, b) => a.or(b),
    };
    // The filter bandwidth first (at the first delay of the grid), then the delay with it:
    // 4 + 11 least-squares problems rather than 4 × 11. Every bandwidth is tried: the start's
    // output error need not fall and rise once along them (a record that starts away from
    // rest, its filters' transients in the estimate, can score best at the highest after a
    // worse second than first), so a search that stops at the first rise can keep a start
    // the fit never recovers from.
    let mut best: Option<(f64, Vec<f64>)> = None;
    let mut best_lambda = None;
    for lambda in bandwidths(p.exps, nyquist) {
        // The filtered outputs do not depend on the delay: once per bandwidth.
        let Some(outputs) = filtered_outputs(p, lambda) else {
            continue;
        };
        let cand = score(svf_estimate(p, lambda, delays[0], &outputs));
        if cand
            .as_ref()
            .is_some_and(|c| best.as_ref().is_none_or(|b| c.0 < b.0))
        {
            best_lambda = Some((lambda, outputs));
        }
        best = better(best, cand);
    }
    if let Some((lambda, outputs)) = best_lambda {
        for &delay in &delays[1..] {
            best = better(best, score(svf_estimate(p, lambda, delay, &outputs)));
        }
    }
    best.map(|(_, t)| t).unwrap_or_else(|| fallback_theta(p))
}

/// The filter bandwidths tried: from 0.2 of the Nyquist frequency down by factors of 2.5, at
/// least four of them, and on down to four cycles over the longest record (8π/span). A fixed
/// fraction of the Nyquist frequency suits a record sampled a few times faster than its
/// dynamics; one sampled a hundred times faster (20 000 samples of a 25 s step) needs a filter
/// far below it, or the equation error sees mostly noise and the start is poor.
fn bandwidths(exps: &[Experiment], nyquist: f64) -> Vec<f64> {
    let span = exps
        .iter()
        .map(|e| e.time[e.time.len() - 1] - e.time[0])
        .fold(0.0, f64::max);
    let lowest = 8.0 * std::f64::consts::PI / span;
    let mut out = Vec::new();
    let mut lambda = 0.2 * nyquist;
    while out.len() < 4 || (lambda >= lowest && out.len() < 12) {
        out.push(lambda);
        lambda /= 2.5;
    }
    out
}

/// A stable, harmless start when no least-squares estimate simulates: poles at −1.
pub(super) fn fallback_theta(p: &OutputError) -> Vec<f64> {
    let l = p.layout;
    let den = poly::from_roots(&vec![faer::c64::new(-1.0, 0.0); l.na]);
    let mut th = vec![0.0; l.len()];
    if l.nb > 0 {
        th[l.nb - 1] = den[l.na];
    }
    th[l.nb..l.nb + l.na].copy_from_slice(&den[1..]);
    th.truncate(l.offsets);
    push_initial(p, &mut th);
    th
}

/// At rest: deviations from the first sample; otherwise the signals as they are (the filters
/// start at zero, so a start away from rest is a transient that decays).
fn at_rest(p: &OutputError) -> bool {
    !matches!(
        p.structure.initial,
        InitialCondition::Zero | InitialCondition::Estimate
    )
}

/// sⁱ·λⁿ/(s + λ)ⁿ of each experiment's output, i = 0 … n.
fn filtered_outputs(p: &OutputError, lambda: f64) -> Option<Vec<Vec<Vec<f64>>>> {
    let n = p.layout.na;
    p.exps
        .iter()
        .map(|exp| {
            let y0 = if at_rest(p) { exp.output[0] } else { 0.0 };
            let dy: Vec<f64> = exp.output.iter().map(|y| y - y0).collect();
            filter_bank(&exp.time, &dy, n + 1, n, lambda, 0.0)
        })
        .collect()
}

/// Equation-error estimate on signals filtered by λⁿ/(s + λ)ⁿ, the input delayed by `delay`;
/// `outputs` the filtered outputs of [`filtered_outputs`] at the same λ.
fn svf_estimate(
    p: &OutputError,
    lambda: f64,
    delay: f64,
    outputs: &[Vec<Vec<f64>>],
) -> Option<Vec<f64>> {
    let l = p.layout;
    let n = l.na;
    let width = l.nb + n;
    // The normal equations, summed over the experiments: each experiment's weighted
    // regressors as columns, their products long dot products.
    let mut gram = vec![0.0; width * width];
    let mut atb = vec![0.0; width];
    let mut cols = vec![Vec::new(); width];
    let mut target = Vec::new();
    for (exp, yf) in p.exps.iter().zip(outputs) {
        let u0 = if at_rest(p) { exp.input[0] } else { 0.0 };
        let du: Vec<f64> = exp.input.iter().map(|u| u - u0).collect();
        let uf = filter_bank(&exp.time, &du, l.nb.max(1), n, lambda, delay)?;
        let len = exp.time.len();
        let weight = &exp.weight[..len];
        // sⁿy = −Σ aᵢ sⁿ⁻ⁱ y + Σ bⱼ s^(m−j) u, with unit-DC models putting a_n on (u − y).
        // A row of weight 0 is a row of zeros: it adds nothing.
        let tied = p.structure.unit_dc_gain;
        for (j, col) in cols[..l.nb].iter_mut().enumerate() {
            let c = &uf[l.nb - 1 - j][..len];
            weighted(col, weight, |k| c[k]);
        }
        for (i, col) in cols[l.nb..].iter_mut().enumerate() {
            let c = &yf[n - 1 - i][..len];
            if tied && i + 1 == n {
                let u_dc = &uf[0][..len];
                weighted(col, weight, |k| u_dc[k] - c[k]);
            } else {
                weighted(col, weight, |k| -c[k]);
            }
        }
        let top = &yf[n][..len];
        weighted(&mut target, weight, |k| top[k]);
        for i in 0..width {
            atb[i] += crate::identify::lm::dot(&cols[i], &target);
            for j in 0..=i {
                gram[i * width + j] += crate::identify::lm::dot(&cols[i], &cols[j]);
            }
        }
    }
    let gram = Mat::from_fn(width, width, |i, j| gram[i.max(j) * width + i.min(j)]);
    let inf = f64::INFINITY;
    let mut lower = vec![-inf; l.nb + n];
    let upper = vec![inf; l.nb + n];
    for v in &mut lower[l.nb..] {
        *v = 1e-6;
    }
    let x = qp::bounded_least_squares_gram(&gram, &atb, &lower, &upper, &[]).ok()?;
    let mut theta = x;
    if l.delay.is_some() {
        theta.push(delay);
    }
    push_initial(p, &mut theta);
    Some(theta)
}

/// `col` set to wₖ·f(k) for every sample k.
fn weighted(col: &mut Vec<f64>, weight: &[f64], f: impl Fn(usize) -> f64) {
    col.clear();
    col.extend(weight.iter().enumerate().map(|(k, w)| w * f(k)));
}

/// The initial-condition entries of θ: each experiment's first output (rest), nothing (zero),
/// or the least-squares initial states (estimate).
pub(super) fn push_initial(p: &OutputError, theta: &mut Vec<f64>) {
    match p.structure.initial {
        InitialCondition::Zero => {}
        InitialCondition::Estimate => {
            theta.extend(std::iter::repeat_n(0.0, p.layout.na * p.exps.len()));
            p.fit_initial_states(theta);
        }
        _ => theta.extend(p.exps.iter().map(|e| e.output[0])),
    }
}

/// sⁱ·λⁿ/(s + λ)ⁿ applied to a signal (with a delay) for i = 0 … count − 1 (count ≤ n + 1).
/// On a uniform grid one simulation of the filter's n states gives them all: in the
/// realisation of [`StateSpace::from_tf`], with w = x/(s + λ)ⁿ, the state x_{n−1−i} is sⁱ·w
/// and sⁿ·w = x − Σⱼ aⱼ·x_{j−1}. Otherwise (or above the 8th order) each is simulated on its own.
fn filter_bank(
    time: &[f64],
    x: &[f64],
    count: usize,
    n: usize,
    lambda: f64,
    delay: f64,
) -> Option<Vec<Vec<f64>>> {
    let general = || {
        (0..count)
            .map(|i| filtered(time, x, i, n, lambda, delay))
            .collect()
    };
    let Some(dt) = crate::simulate::uniform_step(time) else {
        return general();
    };
    let den = poly::from_roots(&vec![faer::c64::new(-lambda, 0.0); n]);
    let mut a = vec![0.0; n * n];
    for j in 0..n {
        a[j] = -den[j + 1];
    }
    for i in 1..n {
        a[i * n + i - 1] = 1.0;
    }
    let mut b = vec![0.0; n];
    b[0] = 1.0;
    let held = crate::simulate::HeldStep::new(n, &a, &b, dt, delay, x.len());
    let bank = Bank {
        v: held.delayed(x.iter().copied()),
        held,
        den: &den[1..],
        gain: lambda.powi(n as i32),
    };
    let mut out = vec![vec![0.0; x.len()]; count];
    // The filter's order known at compile time for the orders the fits allow (up to 8).
    match n {
        1 => bank.run::<1>(&mut out),
        2 => bank.run::<2>(&mut out),
        3 => bank.run::<3>(&mut out),
        4 => bank.run::<4>(&mut out),
        5 => bank.run::<5>(&mut out),
        6 => bank.run::<6>(&mut out),
        7 => bank.run::<7>(&mut out),
        8 => bank.run::<8>(&mut out),
        _ => return general(),
    }
    Some(out)
}

/// The filter of [`filter_bank`] on a uniform grid: its discretised update, the delayed input
/// and the denominator's coefficients after the leading 1.
struct Bank<'a> {
    held: crate::simulate::HeldStep,
    v: Vec<f64>,
    den: &'a [f64],
    gain: f64,
}

impl Bank<'_> {
    /// Output i at sample k: the state x_{n−1−i} (sⁱ·w), or for i = n, sⁿ·w.
    fn run<const N: usize>(&self, out: &mut [Vec<f64>]) {
        let h = &self.held;
        let phi: [[f64; N]; N] = std::array::from_fn(|r| std::array::from_fn(|c| h.phi[r * N + c]));
        let g1: [f64; N] = std::array::from_fn(|r| h.g1[r]);
        let g2: [f64; N] = std::array::from_fn(|r| h.g2[r]);
        let den: [f64; N] = std::array::from_fn(|j| self.den[j]);
        let dot = |a: &[f64; N], b: &[f64; N]| (0..N).map(|j| a[j] * b[j]).sum::<f64>();
        let mut z = [0.0; N];
        for k in 0..out.first().map_or(0, Vec::len) {
            for (i, o) in out.iter_mut().enumerate() {
                o[k] = self.gain
                    * if i < N {
                        z[N - 1 - i]
                    } else {
                        h.now(&self.v, k) - dot(&den, &z)
                    };
            }
            let (u1, u2) = (self.v[k], self.v[k + 1]);
            z = std::array::from_fn(|r| dot(&phi[r], &z) + g1[r] * u1 + g2[r] * u2);
        }
    }
}

/// sⁱ λⁿ/(s + λ)ⁿ applied to a signal (with a delay), by exact simulation.
pub(super) fn filtered(
    time: &[f64],
    x: &[f64],
    i: usize,
    n: usize,
    lambda: f64,
    delay: f64,
) -> Option<Vec<f64>> {
    let den = poly::from_roots(&vec![faer::c64::new(-lambda, 0.0); n]);
    let mut num = vec![lambda.powi(n as i32)];
    num.extend(std::iter::repeat_n(0.0, i));
    let f = TransferFunction::with_delay(num, den, delay).ok()?;
    forced_response(&f, time, x, None).ok().map(|r| r.output)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::time_grid;
    use crate::synth::Rng;

    /// A record of `g` driven by steps of random level held 0.5–2.5 s, with white noise, the
    /// input and the output `offset` above their levels at rest (a unit-gain `g` resting at
    /// that input).
    fn record(
        g: &TransferFunction,
        span: f64,
        dt: f64,
        noise: f64,
        seed: u64,
        offset: f64,
    ) -> Experiment {
        let mut rng = Rng::new(seed);
        let time = time_grid(span, dt);
        let (mut level, mut next) = (0.0, 0.5);
        let input: Vec<f64> = time
            .iter()
            .map(|&t| {
                if t >= next {
                    level = 2.0 * rng.uniform() - 1.0;
                    next = t + 0.5 + 2.0 * rng.uniform();
                }
                level
            })
            .collect();
        let clean = forced_response(g, &time, &input, None)
            .expect("simulates")
            .output;
        let output = clean
            .iter()
            .map(|y| y + offset + noise * rng.normal())
            .collect();
        Experiment {
            weight: vec![1.0; time.len()],
            time,
            input: input.iter().map(|u| u + offset).collect(),
            output,
        }
    }

    /// The fit from the chosen start, held to the lowest cost the fits from each bandwidth end
    /// at (to 1e-6 of it; `case` names the record in a failure), with that lowest cost and
    /// whether some bandwidth ends in a worse minimum.
    fn chosen_against_ladder(
        exps: &[Experiment],
        s: &Structure,
        case: &str,
    ) -> (Estimate, f64, bool) {
        let chosen = estimate_from(exps, s, &LmSettings::default(), None, None).expect("fits");
        let ends = ladder_fits(exps, s);
        let best = ends.iter().fold(f64::INFINITY, |a, e| a.min(e.1));
        assert!(
            chosen.lm.sse <= best * (1.0 + 1e-6),
            "{case}: the chosen start's fit ends at {} ({:?}) against {best}; each bandwidth's: {ends:?}",
            chosen.lm.sse,
            chosen.lm.status
        );
        let trap = ends.iter().any(|e| e.1 > best * (1.0 + 1e-6));
        (chosen, best, trap)
    }

    /// Each bandwidth of the ladder with the cost its fit ends at, started from that
    /// bandwidth's best estimate over the delay grid (bandwidths that give no start or no fit
    /// left out).
    fn ladder_fits(exps: &[Experiment], s: &Structure) -> Vec<(f64, f64)> {
        let p = OutputError {
            exps,
            structure: *s,
            layout: Layout::new(s, exps.len()),
        };
        let delays: Vec<f64> = match s.delay {
            DelayOption::Estimate => (0..=10)
                .map(|k| k as f64 * max_delay(exps).min(0.5) / 10.0)
                .collect(),
            _ => vec![0.0],
        };
        let mut r = vec![0.0; p.len()];
        let nyquist = std::f64::consts::PI / exps[0].sample_time();
        bandwidths(exps, nyquist)
            .into_iter()
            .filter_map(|lambda| {
                let outputs = filtered_outputs(&p, lambda)?;
                let start = delays
                    .iter()
                    .filter_map(|&d| svf_estimate(&p, lambda, d, &outputs))
                    .filter_map(|th| {
                        p.eval(&th, &mut r)
                            .then(|| (r.iter().map(|v| v * v).sum::<f64>(), th))
                    })
                    .min_by(|a, b| a.0.total_cmp(&b.0))?
                    .1;
                let fit = estimate_from(exps, s, &LmSettings::default(), Some(start), None).ok()?;
                (!super::super::failed(&fit)).then_some((lambda, fit.lm.sse))
            })
            .collect()
    }

    /// The start is the filter estimate of lowest output error over the ladder of bandwidths.
    /// On records unlike the sample data (dynamics from 0.5 to 20 rad/s, sampled from
    /// near their Nyquist frequency to 250 times faster, one to four poles, lightly damped
    /// pairs, zeros, a delay estimated, noise), the fit from that start reaches the
    /// lowest cost of the fits started from each bandwidth of the whole ladder (each at its
    /// best delay of the grid).
    /// The tolerance, 1e-6 of the cost, is far above the LM's own (1e-10) and far below what
    /// another local minimum would differ by.
    #[test]
    fn the_chosen_bandwidth_starts_the_fit_where_the_best_of_the_whole_ladder_ends() {
        let tf = |num: Vec<f64>, den: Vec<f64>, delay: f64| {
            TransferFunction::with_delay(num, den, delay).expect("valid")
        };
        let cases = [
            // (model, span, dt, noise, poles, zeros, delay)
            (
                tf(vec![4.0], vec![1.0, 1.6, 4.0], 0.0),
                20.0,
                0.02,
                0.02,
                2,
                0,
                DelayOption::None,
            ),
            (
                tf(vec![0.25], vec![1.0, 0.7, 0.25], 0.0),
                40.0,
                0.008,
                0.01,
                2,
                0,
                DelayOption::None,
            ),
            (
                tf(vec![400.0], vec![1.0, 16.0, 400.0], 0.0),
                12.0,
                0.03,
                0.02,
                2,
                0,
                DelayOption::None,
            ),
            (
                tf(
                    vec![4.5, 9.0],
                    poly::mul(&[1.0, 1.0], &[1.0, 2.0, 9.0]),
                    0.0,
                ),
                20.0,
                0.05,
                0.01,
                3,
                1,
                DelayOption::None,
            ),
            (
                tf(vec![1.0], vec![1.0, 0.5], 0.3),
                30.0,
                0.05,
                0.02,
                1,
                0,
                DelayOption::Estimate,
            ),
            (
                tf(vec![4.0], vec![1.0, 0.2, 4.0], 0.0),
                30.0,
                0.05,
                0.05,
                2,
                0,
                DelayOption::None,
            ),
            (
                tf(vec![25.0], vec![1.0, 0.5, 25.0], 0.25),
                30.0,
                0.05,
                0.05,
                2,
                0,
                DelayOption::Estimate,
            ),
            (
                tf(
                    vec![36.0],
                    poly::mul(&[1.0, 0.2, 1.0], &[1.0, 0.6, 36.0]),
                    0.0,
                ),
                40.0,
                0.03,
                0.02,
                4,
                0,
                DelayOption::None,
            ),
            (
                tf(
                    vec![-1.0, 2.0],
                    poly::mul(&[1.0, 3.0], &[1.0, 0.4, 1.0]),
                    0.4,
                ),
                30.0,
                0.05,
                0.05,
                3,
                1,
                DelayOption::Estimate,
            ),
        ];
        for (i, (g, span, dt, noise, poles, zeros, delay)) in cases.into_iter().enumerate() {
            let exp = record(&g, span, dt, noise, 40 + i as u64, 0.0);
            let s = Structure::for_tests(poles, zeros, delay, InitialCondition::Rest);
            let case = format!("case {i}");
            let (_, best, _) = chosen_against_ladder(std::slice::from_ref(&exp), &s, &case);
            assert!(best.is_finite(), "{case}: no bandwidth gave a fit");
        }
    }

    #[test]
    fn the_filter_bank_gives_each_filtered_derivative_as_its_own_simulation_does() {
        let t = time_grid(4.0, 0.03);
        let x: Vec<f64> = t
            .iter()
            .map(|&t| if t > 0.4 { 1.0 } else { 0.0 } + 0.3 * (2.1 * t).sin())
            .collect();
        // Every order the fits allow, each its own compiled size.
        for n in 1..=8 {
            for delay in [0.0, 0.06, 0.071] {
                let bank = filter_bank(&t, &x, n + 1, n, 7.0, delay).expect("uniform");
                for (i, got) in bank.iter().enumerate() {
                    let own = filtered(&t, &x, i, n, 7.0, delay).expect("simulates");
                    // Both are exact ZOH of the same system; only rounding differs.
                    for (a, b) in got.iter().zip(&own) {
                        assert!(
                            (a - b).abs() < 1e-10 * (1.0 + b.abs()),
                            "n {n} i {i}: {a} vs {b}"
                        );
                    }
                }
            }
        }
    }

    /// The simulator's sample height flight (data/height_kp1.0.csv: hover at 1 m, a 0.5 m step
    /// at 5 s) fitted h_ref → h from an estimated initial state, the filters seeing the 1 m
    /// levels as they are: the start's output error over the bandwidths, lowest first, falls
    /// to 0.6 rad/s, rises, then drops below all at the highest, so a search that stopped at
    /// the first rise kept a start from which the fit ran to its iteration limit at a fit near
    /// 60 %.
    /// The chosen start's fit ends where the best of the ladder's does (fit 97 %).
    #[test]
    fn the_sample_flight_from_an_estimated_state_starts_from_the_best_of_the_ladder() {
        let csv = crate::synth::height_log(&crate::synth::sample_height_truth()).to_csv();
        let log = FlightLog::from_csv("height.csv", csv.as_bytes(), "t").expect("valid");
        let (time, r, h) = (log.time(), log.column("h_ref"), log.column("h"));
        let exp = Experiment {
            weight: vec![1.0; time.len()],
            time: time.to_vec(),
            input: r.expect("h_ref").to_vec(),
            output: h.expect("h").to_vec(),
        };
        let s = Structure::for_tests(2, 0, DelayOption::None, InitialCondition::Estimate);
        let exps = std::slice::from_ref(&exp);
        let (chosen, _, _) = chosen_against_ladder(exps, &s, "the sample flight");
        assert!(chosen.fit_percent > 95.0, "fit {:.1} %", chosen.fit_percent);
    }

    /// Sixty random second-order records (ωn 0.5–20 rad/s, ζ 0.03–0.53, 0.2–1.2 × the step
    /// that puts 0.3/ωn in a sample (at most 50 ms), every other one with a delay of up to
    /// 0.3 s estimated, noise up to 0.1; every third resting at 1 before its first step and
    /// fitted with its initial state estimated, the filters then seeing the levels as they
    /// are): some bandwidths of the ladder start the fit in a worse minimum (the lowest on some
    /// records, the highest on others), and the chosen start never does.
    #[test]
    fn on_random_records_the_chosen_start_is_never_in_a_worse_minimum_than_the_ladder_has() {
        let mut rng = Rng::new(7);
        let mut traps = 0;
        for case in 0..60 {
            let wn = 0.5 * 40f64.powf(rng.uniform());
            let zeta = 0.03 + 0.5 * rng.uniform();
            let dt = (0.3 / wn).min(0.05) * (0.2 + rng.uniform());
            let delay = if case % 2 == 0 {
                0.0
            } else {
                0.3 * rng.uniform()
            };
            let den = vec![1.0, 2.0 * zeta * wn, wn * wn];
            let g = TransferFunction::with_delay(vec![wn * wn], den, delay).expect("valid");
            let away = case % 3 == 2;
            let offset = if away { 1.0 } else { 0.0 };
            let exp = record(&g, 30.0, dt, 0.1 * rng.uniform(), case, offset);
            let s = Structure::for_tests(
                2,
                0,
                match delay > 0.0 {
                    true => DelayOption::Estimate,
                    false => DelayOption::None,
                },
                match away {
                    true => InitialCondition::Estimate,
                    false => InitialCondition::Rest,
                },
            );
            let label = format!(
                "case {case} (wn {wn:.2}, zeta {zeta:.2}, dt {dt:.4}, delay {delay:.2}, resting at {offset})"
            );
            let (_, _, trap) = chosen_against_ladder(std::slice::from_ref(&exp), &s, &label);
            traps += usize::from(trap);
        }
        // The check has teeth: 5 of these 60 have a bandwidth that leads elsewhere.
        assert!(traps >= 5, "only {traps} records with a trap in the ladder");
    }
}
