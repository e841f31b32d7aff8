//! The physical height loop with its delay inside: m·ḧ(t) = F(t − T),
//! F_k = kp·(r_k − h_k) − kd·ḣ_k computed at each sample time t_k and held until the next.
//!
//! The plant is a double integrator under a piecewise-constant force, so it is integrated
//! exactly between events: the sample times (where the controller reads h, ḣ and computes F_k)
//! and the switch times t_k + T (where F_k reaches the vehicle). A fractional-sample delay is
//! as exact as a whole-sample one. Heights are deviations from the level the experiment rests
//! at, which is a fitted offset h0.

use super::super::lm::Residuals;
use super::super::{DelayOption, Experiment};
use crate::model::pade;
use crate::model::{poly, ModelError, TransferFunction};

/// Heights at `time` of the loop with mass `m`, gain `kd`, outer gain `kp` and delay `delay`,
/// for a reference `r` (deviations from rest).
pub fn simulate_loop(time: &[f64], r: &[f64], m: f64, kd: f64, kp: f64, delay: f64) -> Vec<f64> {
    simulate_loop_states(time, r, m, kd, kp, delay).0
}

/// Heights and vertical speeds at `time` of the loop (see [`simulate_loop`]).
pub fn simulate_loop_states(
    time: &[f64],
    r: &[f64],
    m: f64,
    kd: f64,
    kp: f64,
    delay: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = time.len();
    let mut out = Vec::with_capacity(n);
    let mut speeds = Vec::with_capacity(n);
    let (mut h, mut v, mut tc) = (0.0, 0.0, time[0]);
    let mut force = vec![0.0; n];
    let mut accel = 0.0;
    let (mut k, mut j) = (0, 0);
    while k < n || j < k {
        // Next event: a sample (k) or a switch (j); at a tie the sample comes first so that
        // with T = 0 the command computed at t_k acts from t_k on.
        let ts = if k < n { time[k] } else { f64::INFINITY };
        let tw = if j < k {
            time[j] + delay
        } else {
            f64::INFINITY
        };
        let te = ts.min(tw);
        if te.is_infinite() {
            break;
        }
        let dt = te - tc;
        h += v * dt + 0.5 * accel * dt * dt;
        v += accel * dt;
        tc = te;
        if ts <= tw {
            out.push(h);
            speeds.push(v);
            force[k] = kp * (r[k] - h) - kd * v;
            k += 1;
        } else {
            accel = force[j] / m;
            j += 1;
        }
    }
    (out, speeds)
}

/// H/Href of the loop with e^(−sT) replaced by its [3/3] Padé approximant P = Pn/Pd:
/// H/Href = kp·Pn / (m s² Pd + Pn (kp + kd s)).
pub fn padé_closed_loop(
    m: f64,
    kd: f64,
    kp: f64,
    delay: f64,
) -> Result<TransferFunction, ModelError> {
    let (pn, pd) = pade(delay, 3)?;
    let num = poly::scale(&pn, kp);
    let den = poly::add(&poly::mul(&[m, 0.0, 0.0], &pd), &poly::mul(&pn, &[kd, kp]));
    TransferFunction::new(num, den)
}

/// The output-error problem of the loop over one or more experiments (each with its kp).
pub struct LoopProblem<'a> {
    exps: Vec<(&'a Experiment, f64)>,
    delay: DelayOption,
    /// Measured vertical speeds per experiment (on its samples) and the weight of their
    /// residuals beside the heights'; a weight of 0 fits the heights alone.
    speeds: Vec<Option<&'a [f64]>>,
    speed_weight: f64,
}

impl<'a> LoopProblem<'a> {
    pub fn new(exps: Vec<(&'a Experiment, f64)>, delay: DelayOption) -> Self {
        let speeds = vec![None; exps.len()];
        Self {
            exps,
            delay,
            speeds,
            speed_weight: 0.0,
        }
    }

    /// The same problem with measured speeds fitted beside the heights, weighted by `weight`
    /// (σ_h/σ_v, so both kinds of residual count by their noise).
    pub fn with_speeds(mut self, speeds: Vec<Option<&'a [f64]>>, weight: f64) -> Self {
        self.speeds = speeds;
        self.speed_weight = weight;
        self
    }

    /// RMS of simulated minus measured speed over the experiments that have speeds.
    pub fn speed_rms(&self, th: &[f64], speeds: &[Option<&[f64]>]) -> Option<f64> {
        let (mut ss, mut n) = (0.0, 0usize);
        for ((_, sim_v), meas) in self.simulate_states(th).into_iter().zip(speeds) {
            if let Some(v) = meas {
                ss += sim_v
                    .iter()
                    .zip(*v)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>();
                n += v.len();
            }
        }
        (n > 0).then(|| (ss / n as f64).sqrt())
    }

    /// How the delay is treated.
    pub fn delay(&self) -> DelayOption {
        self.delay
    }

    fn estimates_delay(&self) -> bool {
        self.delay == DelayOption::Estimate
    }

    fn offset_index(&self) -> usize {
        2 + usize::from(self.estimates_delay())
    }

    /// (m, kd, T) from θ.
    pub fn physical(&self, th: &[f64]) -> (f64, f64, f64) {
        let t = match self.delay {
            DelayOption::Estimate => th[2],
            DelayOption::None => 0.0,
            DelayOption::Fixed(t) => t,
        };
        (th[0], th[1], t)
    }

    pub fn names(&self) -> Vec<String> {
        let mut n = vec!["mass_kg".to_string(), "kd".to_string()];
        if self.estimates_delay() {
            n.push("delay_s".into());
        }
        n.extend((0..self.exps.len()).map(|e| format!("h0[{e}]")));
        n
    }

    /// Box bounds: a physical mass and gain, a delay up to 1 s.
    pub fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let mut lo = vec![1e-3, 0.0];
        let mut hi = vec![1e3, 1e4];
        if self.estimates_delay() {
            lo.push(0.0);
            hi.push(1.0);
        }
        lo.extend(self.exps.iter().map(|_| f64::NEG_INFINITY));
        hi.extend(self.exps.iter().map(|_| f64::INFINITY));
        (lo, hi)
    }

    /// θ0 from a delay-free estimate of m and kd, the delay from a grid search.
    pub fn initial(&self, mass: f64, kd: f64, offsets: Vec<f64>) -> Vec<f64> {
        let mass = if mass.is_finite() && mass > 0.0 {
            mass
        } else {
            0.5
        };
        let kd = if kd.is_finite() && kd >= 0.0 {
            kd
        } else {
            mass
        };
        let build = |t: Option<f64>| {
            let mut th = vec![mass, kd];
            th.extend(t);
            th.extend(offsets.iter().copied());
            th
        };
        if !self.estimates_delay() {
            return build(None);
        }
        let mut r = vec![0.0; self.len()];
        let mut best = (f64::INFINITY, build(Some(0.0)));
        for i in 0..=20 {
            let th = build(Some(i as f64 * 0.025));
            if self.eval(&th, &mut r) {
                let sse: f64 = r.iter().map(|v| v * v).sum();
                if sse < best.0 {
                    best = (sse, th);
                }
            }
        }
        best.1
    }

    /// The simulated heights (offset included) of every experiment.
    pub fn simulate_all(&self, th: &[f64]) -> Vec<Vec<f64>> {
        self.simulate_states(th)
            .into_iter()
            .map(|(h, _)| h)
            .collect()
    }

    /// Simulated heights (offset included) and vertical speeds of every experiment.
    fn simulate_states(&self, th: &[f64]) -> Vec<(Vec<f64>, Vec<f64>)> {
        let (m, kd, t) = self.physical(th);
        self.exps
            .iter()
            .enumerate()
            .map(|(e, (exp, kp))| {
                let r0 = exp.input[0];
                let r: Vec<f64> = exp.input.iter().map(|v| v - r0).collect();
                let h0 = th[self.offset_index() + e];
                let (h, v) = simulate_loop_states(&exp.time, &r, m, kd, *kp, t);
                (h.into_iter().map(|h| h + h0).collect(), v)
            })
            .collect()
    }
}

impl Residuals for LoopProblem<'_> {
    fn len(&self) -> usize {
        let heights: usize = self.exps.iter().map(|(e, _)| e.used()).sum();
        let speeds: usize = if self.speed_weight > 0.0 {
            self.speeds.iter().flatten().map(|v| v.len()).sum()
        } else {
            0
        };
        heights + speeds
    }
    fn blocks(&self) -> Vec<usize> {
        let mut b: Vec<usize> = self.exps.iter().map(|(e, _)| e.used()).collect();
        if self.speed_weight > 0.0 {
            b.extend(self.speeds.iter().flatten().map(|v| v.len()));
        }
        b
    }
    fn eval(&self, th: &[f64], out: &mut [f64]) -> bool {
        let mut i = 0;
        let sims = self.simulate_states(th);
        for ((exp, _), (sim, _)) in self.exps.iter().zip(&sims) {
            for k in 0..exp.time.len() {
                if exp.weight[k] > 0.0 {
                    out[i] = exp.weight[k] * (sim[k] - exp.output[k]);
                    i += 1;
                }
            }
        }
        if self.speed_weight > 0.0 {
            for ((_, v), meas) in sims.iter().zip(&self.speeds) {
                for (a, b) in v.iter().zip(meas.iter().flat_map(|m| m.iter())) {
                    out[i] = self.speed_weight * (a - b);
                    i += 1;
                }
            }
        }
        out.iter().all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::{step_response, time_grid};

    #[test]
    fn without_delay_and_with_fast_sampling_the_loop_is_equation_41() {
        // The controller is sampled (held over dt), so the match to the continuous closed loop
        // is O(dt): 1 ms sampling keeps the difference below 2e-3 of the step.
        let (m, kd, kp) = (0.42, 1.2, 1.0);
        let t = time_grid(10.0, 1e-3);
        let r = vec![1.0; t.len()];
        let h = simulate_loop(&t, &r, m, kd, kp, 0.0);
        let g = TransferFunction::new(vec![kp / m], vec![1.0, kd / m, kp / m]).expect("valid");
        let y = step_response(&g, &t).expect("sim").output;
        for k in 0..t.len() {
            assert!(
                (h[k] - y[k]).abs() < 2e-3,
                "t {}: {} vs {}",
                t[k],
                h[k],
                y[k]
            );
        }
    }

    #[test]
    fn a_delay_holds_the_response_at_rest_until_it_has_passed() {
        let t = time_grid(2.0, 0.065);
        let h = simulate_loop(&t, &vec![1.0; t.len()], 0.42, 1.0, 1.0, 0.2);
        for (hk, tk) in h.iter().zip(&t) {
            if *tk <= 0.2 {
                assert_eq!(*hk, 0.0);
            }
        }
        assert!(h[t.len() - 1] > 0.1);
    }

    #[test]
    fn the_pade_closed_loop_has_the_loop_dc_gain_and_order_five() {
        let g = padé_closed_loop(0.42, 1.0, 1.0, 0.1).expect("valid");
        assert_eq!(g.order(), 5);
        assert!((g.dc_gain() - 1.0).abs() < 1e-12);
    }
}
