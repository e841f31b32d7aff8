//! The `plant` structure: the drone's own dynamics fitted to the command it was sent, where the
//! log records it. With the vertical-speed reference the outer loop sent (`vz_ref`) and the
//! measured speed the drone's inner loop acts on (`vz`), the thrust is known up to kd,
//! F = vz_ref − kd·vz, and the plant m·ḧ(t) = F(t − T) is an open-loop problem:
//!
//!   h_k = h0 + v0·(t_k − t_0) + (A_k(T) − kd·B_k(T))/m,
//!
//! A and B the exact double integrals of the held, delayed vz_ref and vz from the window's start.
//! Its errors are then the altimeter's own noise (white), not the loop's response to it: the
//! closed-loop output error carries the noise fed back through the loop, whose spectrum vanishes
//! at low frequency (the loop's sensitivity has the double integrator's zeros) and which no
//! finite AR noise model whitens. So plain least squares is efficient here and its classical
//! intervals hold (README: coverage over simulated flights). m, kd and T are the loop's own
//! physics: the model, its bands, validation and planning are the loop's.
//!
//! The start: for each delay on a grid the problem is linear in (1/m, kd/m, h0, v0), solved by
//! least squares; the best is refined by bounded Levenberg–Marquardt over (m, kd, T, h0, v0).

use super::*;
use crate::identify::lm::{self, Residuals};
use faer::linalg::solvers::Solve;
use faer::Mat;

/// One window of the plant problem: its samples and the logged command and speed on them.
struct Window<'a> {
    exp: &'a Experiment,
    command: &'a [f64],
    speed: &'a [f64],
}

/// θ = [m, kd, T?, h0 per window, v0 per window].
struct PlantProblem<'a> {
    windows: Vec<Window<'a>>,
    delay: DelayOption,
}

impl PlantProblem<'_> {
    fn estimates_delay(&self) -> bool {
        self.delay == DelayOption::Estimate
    }

    fn offset(&self) -> usize {
        2 + usize::from(self.estimates_delay())
    }

    fn delay_of(&self, th: &[f64]) -> f64 {
        match self.delay {
            DelayOption::Estimate => th[2],
            DelayOption::None => 0.0,
            DelayOption::Fixed(t) => t,
        }
    }

    fn names(&self) -> Vec<String> {
        let mut n = vec!["mass_kg".to_string(), "kd".to_string()];
        if self.estimates_delay() {
            n.push("delay_s".into());
        }
        let e = self.windows.len();
        n.extend((0..e).map(|i| format!("h0[{i}]")));
        n.extend((0..e).map(|i| format!("v0[{i}]")));
        n
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let mut lo = vec![1e-3, 0.0];
        let mut hi = vec![1e3, 1e4];
        if self.estimates_delay() {
            lo.push(0.0);
            hi.push(1.0);
        }
        let free = 2 * self.windows.len();
        lo.extend(vec![f64::NEG_INFINITY; free]);
        hi.extend(vec![f64::INFINITY; free]);
        (lo, hi)
    }

    /// The heights each window's θ predicts, on all its samples.
    fn predict(&self, th: &[f64]) -> Vec<Vec<f64>> {
        let (m, kd, t) = (th[0], th[1], self.delay_of(th));
        let e = self.windows.len();
        self.windows
            .iter()
            .enumerate()
            .map(|(i, w)| {
                let a = held_double_integral(&w.exp.time, w.command, t);
                let b = held_double_integral(&w.exp.time, w.speed, t);
                let (h0, v0) = (th[self.offset() + i], th[self.offset() + e + i]);
                let t0 = w.exp.time[0];
                w.exp
                    .time
                    .iter()
                    .zip(a.iter().zip(&b))
                    .map(|(tk, (ak, bk))| h0 + v0 * (tk - t0) + (ak - kd * bk) / m)
                    .collect()
            })
            .collect()
    }

    /// The start: the linear least squares at each delay of a grid, the best of them.
    fn start(&self) -> Option<Vec<f64>> {
        let delays: Vec<f64> = match self.delay {
            DelayOption::Estimate => (0..=40).map(|i| i as f64 * 0.0125).collect(),
            DelayOption::None => vec![0.0],
            DelayOption::Fixed(t) => vec![t],
        };
        let e = self.windows.len();
        let p = 2 + 2 * e;
        let mut best: Option<(f64, Vec<f64>)> = None;
        for t in delays {
            // Columns: A, −B (shared), then 1 and t − t0 per window.
            let mut rows: Vec<(Vec<f64>, f64)> = Vec::new();
            for (i, w) in self.windows.iter().enumerate() {
                let a = held_double_integral(&w.exp.time, w.command, t);
                let b = held_double_integral(&w.exp.time, w.speed, t);
                let t0 = w.exp.time[0];
                for k in 0..w.exp.time.len() {
                    if w.exp.weight[k] <= 0.0 {
                        continue;
                    }
                    let mut x = vec![0.0; p];
                    x[0] = a[k];
                    x[1] = -b[k];
                    x[2 + i] = 1.0;
                    x[2 + e + i] = w.exp.time[k] - t0;
                    rows.push((x, w.exp.output[k]));
                }
            }
            let xtx = Mat::from_fn(p, p, |r, c| {
                rows.iter().map(|(x, _)| x[r] * x[c]).sum::<f64>()
            });
            let xty = Mat::from_fn(p, 1, |r, _| rows.iter().map(|(x, y)| x[r] * y).sum::<f64>());
            let Ok(llt) = xtx.llt(faer::Side::Lower) else {
                continue;
            };
            let beta = llt.solve(&xty);
            let sse: f64 = rows
                .iter()
                .map(|(x, y)| {
                    let fit: f64 = (0..p).map(|j| x[j] * beta[(j, 0)]).sum();
                    (y - fit).powi(2)
                })
                .sum();
            let (inv_m, kd_over_m): (f64, f64) = (beta[(0, 0)], beta[(1, 0)]);
            if !(sse.is_finite() && inv_m > 0.0) {
                continue;
            }
            let mut th = vec![1.0 / inv_m, (kd_over_m / inv_m).max(0.0)];
            if self.estimates_delay() {
                th.push(t);
            }
            th.extend((0..2 * e).map(|j| beta[(2 + j, 0)]));
            if best.as_ref().is_none_or(|(s, _)| sse < *s) {
                best = Some((sse, th));
            }
        }
        best.map(|(_, th)| th)
    }
}

impl Residuals for PlantProblem<'_> {
    fn len(&self) -> usize {
        self.windows.iter().map(|w| w.exp.used()).sum()
    }
    fn blocks(&self) -> Vec<usize> {
        self.windows.iter().map(|w| w.exp.used()).collect()
    }
    fn eval(&self, th: &[f64], out: &mut [f64]) -> bool {
        let mut i = 0;
        for (w, pred) in self.windows.iter().zip(self.predict(th)) {
            for k in 0..w.exp.time.len() {
                if w.exp.weight[k] > 0.0 {
                    out[i] = w.exp.weight[k] * (pred[k] - w.exp.output[k]);
                    i += 1;
                }
            }
        }
        out.iter().all(|v| v.is_finite())
    }
}

/// ∫∫ u from `time[0]`, at every sample time, for `u` held from each sample and reaching the
/// plant `delay` s later (before the first sample arrives, its value: the window starts at
/// rest). Exact: the integrand is piecewise constant between the events.
pub fn held_double_integral(time: &[f64], u: &[f64], delay: f64) -> Vec<f64> {
    let n = time.len();
    let mut out = Vec::with_capacity(n);
    let (mut h, mut v, mut tc) = (0.0, 0.0, time[0]);
    let mut value = u[0];
    let (mut k, mut j) = (0, 0);
    while k < n {
        let ts = time[k];
        let tw = if j < n {
            time[j] + delay
        } else {
            f64::INFINITY
        };
        let te = ts.min(tw);
        let dt = te - tc;
        h += v * dt + 0.5 * value * dt * dt;
        v += value * dt;
        tc = te;
        if tw < ts {
            value = u[j];
            j += 1;
        } else {
            out.push(h);
            k += 1;
        }
    }
    out
}

/// The plant structure over `group` (see the module's docs): needs the logged command and
/// speed in every window.
pub(super) fn fit_plant(
    group: &[Prepared],
    opts: &HeightOptions,
    settings: &LmSettings,
) -> Result<HeightFit, IdentifyError> {
    let mut windows = Vec::new();
    for p in group {
        let (Some(command), Some(speed)) = (p.command.as_deref(), p.speed.as_deref()) else {
            return Err(IdentifyError::InvalidOption {
                name: "structure",
                message: format!(
                    "{}: the plant structure needs the logged vertical-speed reference and measured speed (vz_ref and vz, or --vz-ref and --vz); use loop",
                    p.data.name
                ),
            });
        };
        windows.push(Window {
            exp: &p.exp,
            command,
            speed,
        });
    }
    let problem = PlantProblem {
        windows,
        delay: opts.delay,
    };
    let theta0 = problem.start().ok_or_else(|| IdentifyError::InvalidOption {
        name: "structure",
        message: "the plant structure found no positive mass at any delay: the logged command does not explain the height (it needs vz to be the speed the drone's own loop acted on, as vz_ref is the command it was sent); use loop".into(),
    })?;
    let (lower, upper) = problem.bounds();
    let lm = lm::minimize(&problem, &theta0, &lower, &upper, settings);
    // The classical errors, or the sandwich (Newey–West) ones where they are larger: what the
    // plant leaves in the residuals (the window's first commands, before it, are taken at
    // rest) cannot narrow the intervals.
    let white = NoiseModel::white(problem.blocks());
    let se = structures::interval_errors(&lm, &white, NoiseKind::Ar);
    let params = structures::params_of(&problem.names(), &lm, &se);
    let (mass, kd, delay) = (lm.theta[0], lm.theta[1], problem.delay_of(&lm.theta));
    // What the model does on the logs: the closed loop run on each window's reference, as the
    // loop structure simulates it (so fit % compares with the other structures').
    let simulation: Vec<Vec<f64>> = group
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let r0 = p.exp.input[0];
            let r: Vec<f64> = p.exp.input.iter().map(|v| v - r0).collect();
            let h0 = lm.theta[problem.offset() + i];
            loop_sim::LoopPhysics::new(mass, kd, delay)
                .simulate(&p.exp.time, &r, p.kp)
                .0
                .into_iter()
                .map(|h| h + h0)
                .collect()
        })
        .collect();
    let exps: Vec<Experiment> = group.iter().map(|p| p.exp.clone()).collect();
    let fit_percent = tf_fit::joint_fit_percent(&exps, &simulation);
    let kp = group[0].kp;
    let errors = structures::white_errors(&lm);
    let mut fit = structures::assemble(
        group,
        HeightStructure::Plant,
        opts,
        &lm,
        &errors,
        fit_percent,
        (vec![kp / mass], vec![1.0, kd / mass, kp / mass]),
        structures::Physical {
            kp_over_m: kp / mass,
            kd_over_m: kd / mass,
            mass,
            kd,
            delay,
        },
        params,
        simulation,
        DelayPlacement::InLoop,
    );
    // Validation runs the closed loop on other logs, whose output errors carry the noise fed
    // back through the loop: the model keeps the AR model of its own closed-loop output errors
    // to turn them into prediction errors there (its intervals are the plant's).
    let mut closed_loop_errors = Vec::new();
    let mut blocks = Vec::new();
    for (p, sim) in group.iter().zip(&fit.simulation) {
        let before = closed_loop_errors.len();
        for k in 0..p.exp.time.len() {
            if p.exp.weight[k] > 0.0 {
                closed_loop_errors.push(sim[k] - p.exp.output[k]);
            }
        }
        blocks.push(closed_loop_errors.len() - before);
    }
    fit.noise_ar = NoiseModel::fit(&closed_loop_errors, &blocks).kept();
    fit.noise_model = "white: the plant's residuals are the altimeter's own noise (the command is logged); noise_ar is the AR model of the closed loop's output errors, for validation on other logs".into();
    fit.correlation = stats::correlation(&lm.jacobian, lm.sse);
    Ok(fit)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_double_integral_of_a_delayed_held_step_is_its_parabola() {
        // u = 1 from t = 0.2 on, delayed 0.13 s: h = (t − 0.33)²/2 after 0.33 s, 0 before.
        let time: Vec<f64> = (0..40).map(|k| k as f64 * 0.05).collect();
        let u: Vec<f64> = time
            .iter()
            .map(|&t| f64::from(u8::from(t >= 0.2 - 1e-12)))
            .collect();
        let h = held_double_integral(&time, &u, 0.13);
        for (t, hk) in time.iter().zip(&h) {
            let want = if *t > 0.33 {
                0.5 * (t - 0.33).powi(2)
            } else {
                0.0
            };
            assert!((hk - want).abs() < 1e-12, "t {t}: {hk} vs {want}");
        }
    }
}
