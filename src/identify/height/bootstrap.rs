//! Intervals of the closed-loop fit from a parametric bootstrap: in full (`bootstrap: N`,
//! opt-in, [`widen`]) and linearised at the estimate (every loop fit, [`fed_back_covariance`]).
//!
//! With the noise inside the loop (the controller acts on the measured height and speed) the
//! loop's output errors are the loop's response to that noise, which no finite AR noise model
//! whitens, and the prediction-error intervals alone are too narrow (README: coverage 71–94 %
//! over simulated flights; 92–99 % with the linearised bootstrap). The full bootstrap flies the
//! fitted loop again, N times, on the window's own time grid and reference, with white
//! measurement noise fed back through the controller as on the drone, holds the
//! logged samples the log held, refits each flight with the same options, and takes the spread
//! of the refitted parameters. Each physical parameter's standard error becomes the larger of
//! the fit's own and that spread. The noise levels come from the fit's residuals: σ of the
//! altimeter from the first differences of the height residuals (where the loop's response to
//! its noise is slow, a difference is the noise's own), the speed's likewise; both by the
//! median absolute deviation, so a few outliers do not set them. Its world is that noise alone:
//! residuals driven by slower disturbances (gusts, the drone's own dynamics) read a small σ, and
//! the intervals stay as they were (README). Where no speed is logged (the kit's logs: t, h_ref
//! and h), the linearised bootstrap reads the speed noise's level off the heights instead, by
//! the shape of its response ([`FedBackMap::read_speed_off_heights`]); the full one, whose
//! refits are its check, draws at the level the fit reports.

use super::*;
use crate::identify::lm::dot;
use crate::synth::Rng;
use faer::Mat;

/// σ of white noise from the first differences of `e` over pairs whose both samples count
/// (weight > 0): median |Δe| / (0.6745·√2); None with fewer than 10 pairs or a median of 0.
fn difference_sigma(e: &[f64], weight: &[f64]) -> Option<f64> {
    let mut d: Vec<f64> = (1..e.len())
        .filter(|&k| weight[k] > 0.0 && weight[k - 1] > 0.0)
        .map(|k| (e[k] - e[k - 1]).abs())
        .filter(|v| v.is_finite())
        .collect();
    if d.len() < 10 {
        return None;
    }
    d.sort_by(f64::total_cmp);
    let median = d[d.len() / 2];
    // A median difference of 0 (a quantised or held reading that mostly repeats) reads no
    // noise at all: no level to draw at.
    (median > 0.0).then(|| median / (0.6745 * std::f64::consts::SQRT_2))
}

/// A logged speed's errors from a model's speed, and the σ of its white noise read off them
/// (every sample counts).
fn speed_noise(speed: &[f64], model: &[f64]) -> (Vec<f64>, Option<f64>) {
    let e: Vec<f64> = speed.iter().zip(model).map(|(a, b)| a - b).collect();
    let sigma = difference_sigma(&e, &vec![1.0; e.len()]);
    (e, sigma)
}

/// The bootstrap of a single-window loop fit: its physical parameters' standard errors widened
/// to the spread of `runs` refits, and what was done added to its method. The reason, and the
/// fit unchanged, where the noise cannot be read off or too few refits succeeded.
pub(super) fn widen(
    fit: &mut HeightFit,
    p: &Prepared,
    opts: &HeightOptions,
    settings: &LmSettings,
    runs: usize,
) -> Result<(), String> {
    let physics = loop_sim::LoopPhysics::new(fit.mass_kg, fit.kd, fit.delay_s);
    let exp = &p.exp;
    let sim = fit.simulation.first().ok_or("the fit kept no simulation")?;
    let residual: Vec<f64> = exp.output.iter().zip(sim).map(|(y, s)| y - s).collect();
    let sigma_h =
        difference_sigma(&residual, &exp.weight).ok_or("too few samples to read the noise off")?;
    let r0 = exp.input[0];
    let r: Vec<f64> = exp.input.iter().map(|v| v - r0).collect();
    let (_, model_speed) = physics.simulate(&exp.time, &r, p.kp);
    // The flights are flown from rest, so the refits start there: auto would choose again on
    // every refit, and refits that fitted the start as well sent a few flights' spread to
    // hundreds of times the estimates' scatter (over 100 simulated flights per kp, the mean
    // standard error of the mass 20–1 300× its RMSE).
    let one = HeightOptions {
        bootstrap: 0,
        structure: HeightStructure::Loop,
        initial: InitialCondition::Rest,
        ..opts.clone()
    };
    let sigma_v = match p.speed.as_deref() {
        Some(v) => speed_noise(v, &model_speed).1,
        // No speed logged: its noise's level as the linearised bootstrap reads it off the
        // heights, so that the refits check the same world.
        None => {
            let group = std::slice::from_ref(p);
            let (problem, pem, speed_weight) =
                super::structures::loop_estimate(group, &one, settings, false)
                    .map_err(|e| e.to_string())?;
            FedBackMap::new(&problem, group, &pem.lm, &pem.noise, speed_weight)?.flights[0].sigma_v
        }
    };
    let h0 = sim[0];
    let names: Vec<String> = fit
        .params
        .iter()
        .filter(|q| !q.is_nuisance())
        .map(|q| q.name.clone())
        .collect();
    let mut draws: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    let n = exp.time.len();
    for run in 0..runs {
        if super::super::budget::spent() {
            break;
        }
        let mut rng = Rng::new(0x5eed_b007 ^ (run as u64).wrapping_mul(0x9E37_79B9));
        let nh: Vec<f64> = (0..n).map(|_| sigma_h * rng.normal()).collect();
        let nv: Vec<f64> = (0..n)
            .map(|_| sigma_v.unwrap_or(0.0) * rng.normal())
            .collect();
        let (h, v) = physics.simulate_with_noise(&exp.time, &r, p.kp, &nh, &nv);
        let mut output: Vec<f64> = (0..n).map(|k| h0 + h[k] + nh[k]).collect();
        for k in 1..n {
            if exp.weight[k] <= 0.0 {
                output[k] = output[k - 1];
            }
        }
        let flown = p.with_data(output, || (0..n).map(|k| v[k] + nv[k]).collect());
        let Ok(refit) =
            super::structures::fit_loop_estimate(std::slice::from_ref(&flown), &one, settings)
        else {
            continue;
        };
        if matches!(refit.status, FitStatus::Failed { .. }) {
            continue;
        }
        for (i, name) in names.iter().enumerate() {
            if let Some(v) = refit.value_of(name) {
                draws[i].push(v);
            }
        }
    }
    let used = draws.first().map_or(0, Vec::len);
    if used < 10 || used * 2 < runs {
        return Err(format!("only {used} of {runs} refits succeeded"));
    }
    for (name, d) in names.iter().zip(&draws) {
        let m = d.iter().sum::<f64>() / d.len() as f64;
        let sd = (d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (d.len() - 1) as f64).sqrt();
        if let Some(q) = fit.params.iter_mut().find(|q| &q.name == name) {
            if sd.is_finite() && sd > q.std_error {
                let t = q.t();
                *q = Param::new(name, q.value, sd, if t.is_finite() { t } else { 1.96 });
                fit.ci95.insert(name.clone(), q.ci95);
            }
        }
    }
    fit.method.push_str(&format!(
        "; bootstrap: each interval then the larger of the above and the spread of {used} refits of the loop flown again with the noise fed back (the parametric bootstrap in full; altimeter sigma {:.2e} m{})",
        sigma_h,
        sigma_v.map_or(String::new(), |s| format!(
            ", speed sigma {s:.2e} m/s{}",
            if p.speed.is_none() {
                " read off the heights"
            } else {
                ""
            }
        ))
    ));
    Ok(())
}

/// The likelihood ratio against the loop acting on the whole logged speed error above which
/// [`FedBackMap::speed_fed_back`] takes it not to.
pub(super) const STRONG_EVIDENCE: f64 = 20.0;

/// The covariance of a loop fit's θ under its own noise fed back.
pub(super) struct FedBack {
    pub covariance: Mat<f64>,
    pub sigma_h: f64,
    pub sigma_v: Option<f64>,
    /// `sigma_v` was read off the heights, no speed being logged
    /// ([`FedBackMap::read_speed_off_heights`]).
    pub speed_from_heights: bool,
    /// Some flight's speed level was read off its heights (in a joint fit, not only the first).
    pub any_speed_from_heights: bool,
    /// The fewest degrees of freedom of a level read off the heights (a speed not logged or a
    /// disturbance), over the flights (see [`FedBackMap::read_speed_off_heights`]).
    pub speed_dof: Option<f64>,
    /// The largest level (m/s) of a disturbance read off a flight's heights beside its logged
    /// speed ([`FedBackMap::read_disturbance_off_heights`]).
    pub disturbance: Option<f64>,
    /// With `speed_dof`, each parameter's interval multiplier in place of 1.96, for the levels'
    /// own uncertainty ([`Pivot`]).
    pub t: Option<Vec<f64>>,
    /// The share of the logged speed's error the loop is taken to act on, as the factor the
    /// draws scale it by (1 all of it; [`FedBackMap::speed_fed_back`]).
    pub speed_fed_back: f64,
    /// The evidence for that choice ([`SpeedChoice::likelihood_ratio`]).
    pub speed_likelihood_ratio: Option<f64>,
    /// [`SpeedChoice::residuals_exceed`].
    pub residuals_exceed: bool,
    /// [`SpeedChoice::beyond_noise`].
    pub beyond_noise: bool,
    /// The heights' observed sum of squares over the one the noise explains (about 1 when
    /// the noise fed back is all there is, above where slower disturbances add to it; with a
    /// share of the speed's error read off it, over the altimeter's noise alone).
    pub explained: f64,
}

/// Each flight's change of its logged heights and speeds, on its samples.
type Changes = Vec<(Vec<f64>, Vec<f64>)>;

/// One draw of the readings' errors per flight: (height, speed).
type Draw = (Vec<Vec<f64>>, Vec<Vec<f64>>);

/// One flight of a [`FedBackMap`]: its fitted loop's response to noise, and the noise.
struct Flight {
    /// The fitted loop's response to its readings' errors, on the flight's samples (linear in
    /// them, so the same from wherever the window starts).
    response: loop_sim::NoiseResponse,
    /// The data's change from the fitted loop's response (data − model), heights and speeds
    /// (empty without a logged speed).
    observed: (Vec<f64>, Vec<f64>),
    sigma_h: f64,
    sigma_v: Option<f64>,
    /// `sigma_v` was read off the heights ([`FedBackMap::read_speed_off_heights`]): no speed
    /// is logged.
    speed_from_heights: bool,
    /// The degrees of freedom of `sigma_v`² read off the heights (None where it is logged, or
    /// where none could be read).
    speed_dof: Option<f64>,
    /// With a speed logged, the level (m/s) of a disturbance the loop acts on as it does on
    /// speed noise but the logged speed does not hold, read off the heights' residuals in
    /// excess of both noises fed back ([`FedBackMap::read_disturbance_off_heights`]), and the
    /// degrees of freedom of its square. None where it was not read (the residuals no larger
    /// than the noise's draws make them) or read as 0.
    disturbance: Option<(f64, Option<f64>)>,
}

/// The autocovariance shapes a level is read off the heights by, for every flight of a map
/// ([`FedBackMap::level_shapes`]).
struct LevelShapes {
    lags: Vec<Lags>,
    /// The mean autocovariance of the refitted heights' change from the altimeter's noise at
    /// its level, and from unit white speed noise the loop acts on, per flight.
    alt: Vec<Vec<f64>>,
    speed: Vec<Vec<f64>>,
    /// Draws apart from those, per flight: the heights' change from the altimeter's noise and
    /// from unit speed noise, for the reading's own scatter.
    kept: Vec<Vec<(Vec<f64>, Vec<f64>)>>,
}

/// The linear map from measurement noise fed back through a fitted loop to the Gauss–Newton
/// step it moves the estimate by ([`fed_back_covariance`]).
pub(super) struct FedBackMap<'a> {
    group: &'a [Prepared],
    noise: &'a NoiseModel,
    speed_weight: Option<f64>,
    /// (JᵀJ)⁻¹Jᵀ, p × n.
    m: Mat<f64>,
    flights: Vec<Flight>,
    /// The fitted loop's heights and speeds' derivatives by each parameter, per flight
    /// (central differences), for the data's change left once a refit has taken its step.
    sensitivity: Vec<Vec<(Vec<f64>, Vec<f64>)>>,
    /// The shapes levels are read off the heights by, once a first reading has made them
    /// ([`Self::take_shapes`]).
    shapes: Option<LevelShapes>,
}

impl<'a> FedBackMap<'a> {
    /// The map at a loop fit's estimate: `lm` its prediction-error fit, `noise` its noise
    /// model, `speed_weight` the weight it gave the measured speeds (None: heights only).
    pub(super) fn new(
        problem: &loop_sim::LoopProblem,
        group: &'a [Prepared],
        lm: &LmReport,
        noise: &'a NoiseModel,
        speed_weight: Option<f64>,
    ) -> Result<Self, String> {
        let theta = &lm.theta;
        let inv = stats::jtj_inverse(&lm.jacobian).ok_or("the fit's Jacobian is singular")?;
        let m = &inv * lm.jacobian.transpose();
        let mut flights = Vec::with_capacity(group.len());
        for (e, p) in group.iter().enumerate() {
            let exp = &p.exp;
            let physics = problem.physics(theta, e);
            let r0 = exp.input[0];
            let r: Vec<f64> = exp.input.iter().map(|v| v - r0).collect();
            let start = problem.start(theta, e);
            let clean = physics.simulate_from(&exp.time, &r, p.kp, start);
            // The fitted heights are the clean response about the window's rest level.
            let h0 = problem.offset(theta, e);
            let residual: Vec<f64> = exp
                .output
                .iter()
                .zip(&clean.0)
                .map(|(y, h)| y - (h + h0))
                .collect();
            let sigma_h = difference_sigma(&residual, &exp.weight)
                .ok_or("too few samples to read the noise off")?;
            let (speed_residual, sigma_v) = p
                .speed
                .as_deref()
                .map_or((Vec::new(), None), |v| speed_noise(v, &clean.1));
            flights.push(Flight {
                response: loop_sim::NoiseResponse::new(&physics, &exp.time, p.kp),
                observed: (residual, speed_residual),
                sigma_h,
                sigma_v,
                speed_from_heights: false,
                speed_dof: None,
                disturbance: None,
            });
        }
        let sensitivity = (0..theta.len())
            .map(|i| {
                let h = 1e-5 * theta[i].abs().max(1e-2);
                let at = |d: f64| {
                    let mut th = theta.clone();
                    th[i] += d;
                    problem.simulate_states(&th)
                };
                let (up, down) = (at(h), at(-h));
                up.iter()
                    .zip(&down)
                    .map(|((hu, vu), (hd, vd))| {
                        let diff = |a: &[f64], b: &[f64]| -> Vec<f64> {
                            a.iter().zip(b).map(|(a, b)| (a - b) / (2.0 * h)).collect()
                        };
                        (diff(hu, hd), diff(vu, vd))
                    })
                    .collect()
            })
            .collect();
        let mut map = Self {
            group,
            noise,
            speed_weight,
            m,
            flights,
            sensitivity,
            shapes: None,
        };
        if group.iter().any(|p| p.speed.is_none()) {
            map.read_speed_off_heights()?;
        }
        Ok(map)
    }

    /// How the logged heights and speeds of each flight move when its altimeter reads
    /// `height_noise` and its speed `speed_noise` (per flight, on its samples) with the loop
    /// acting on the altimeter's reading and on `speed_fed_back` (0 to 1) times the speed's
    /// error: the loop's response plus each reading's error itself, as logged. The fits fly
    /// their draws many at once ([`Self::data_changes`]); the tests, one at a time.
    #[cfg(test)]
    pub(super) fn data_change(
        &self,
        height_noise: &[Vec<f64>],
        speed_noise: &[Vec<f64>],
        speed_fed_back: f64,
    ) -> Changes {
        let acted: Vec<Vec<f64>> = speed_noise
            .iter()
            .map(|nv| nv.iter().map(|v| speed_fed_back * v).collect())
            .collect();
        self.flown(height_noise, speed_noise, &acted)
    }

    /// How the logged heights and speeds of each flight move, for each of many draws of its
    /// readings' errors (height, speed; per flight, on its samples), with the loop acting on
    /// the altimeter's reading and on `speed_fed_back` (0 to 1) times the speed's error: the
    /// loop's response plus each reading's error itself, as logged.
    fn data_changes(&self, draws: &[Draw], speed_fed_back: f64) -> Vec<Changes> {
        let acted: Vec<Vec<Vec<f64>>> = draws
            .iter()
            .map(|(_, speed)| {
                speed
                    .iter()
                    .map(|nv| nv.iter().map(|v| speed_fed_back * v).collect())
                    .collect()
            })
            .collect();
        let flights: Vec<[&[Vec<f64>]; 3]> = draws
            .iter()
            .zip(&acted)
            .map(|((h, v), a)| [h.as_slice(), v.as_slice(), a.as_slice()])
            .collect();
        self.flown_many(&flights)
    }

    /// [`Self::data_change`] with the speed error the loop acts on given apart from the one
    /// logged.
    #[cfg(test)]
    pub(super) fn flown(
        &self,
        height_noise: &[Vec<f64>],
        speed_noise: &[Vec<f64>],
        acted: &[Vec<f64>],
    ) -> Changes {
        let mut one = self.flown_many(&[[height_noise, speed_noise, acted]]);
        one.pop().unwrap_or_default()
    }

    /// [`Self::data_changes`] with the speed error the loop acts on given apart from the one
    /// logged: each draw is [height noise, speed noise, speed error acted on], per flight.
    /// The responses are computed four at a time ([`loop_sim::NoiseResponse::respond_lanes`]), the
    /// same numbers as one at a time.
    pub(super) fn flown_many(&self, draws: &[[&[Vec<f64>]; 3]]) -> Vec<Changes> {
        const LANES: usize = 4;
        let mut out: Vec<Changes> = vec![Vec::with_capacity(self.flights.len()); draws.len()];
        for (e, f) in self.flights.iter().enumerate() {
            let logged = |d: &[&[Vec<f64>]; 3], (mut h, mut v): (Vec<f64>, Vec<f64>)| {
                h.iter_mut().zip(&d[0][e]).for_each(|(h, n)| *h += n);
                v.iter_mut().zip(&d[1][e]).for_each(|(v, n)| *v += n);
                (h, v)
            };
            let mut at = 0;
            for chunk in draws.chunks(LANES) {
                if let Ok(four) = <&[_; LANES]>::try_from(chunk) {
                    let nh = std::array::from_fn(|l| four[l][0][e].as_slice());
                    let acted = std::array::from_fn(|l| four[l][2][e].as_slice());
                    let responses = f.response.respond_lanes::<LANES>(nh, acted);
                    for (d, r) in four.iter().zip(responses) {
                        out[at].push(logged(d, r));
                        at += 1;
                    }
                } else {
                    for d in chunk {
                        out[at].push(logged(d, f.response.respond(&d[0][e], &d[2][e])));
                        at += 1;
                    }
                }
            }
        }
        out
    }

    /// The prediction errors' change at θ̂ for a change of the data: the fit's residuals are
    /// weight·(model − data), heights of every flight first, then the speeds.
    fn residual_change(
        &self,
        change: &[(Vec<f64>, Vec<f64>)],
        out: &mut [f64],
    ) -> Result<(), String> {
        let mut rows = 0;
        for (i, row) in self.output_rows().enumerate() {
            let (dh, dv) = change
                .get(row.flight)
                .ok_or("a flight without its change")?;
            let d = if row.speed { dv } else { dh };
            let d = d
                .get(row.sample)
                .ok_or("a change shorter than its flight")?;
            *out.get_mut(i).ok_or("more output errors than the fit's")? = -row.weight * d;
            rows = i + 1;
        }
        if rows != out.len() {
            return Err(format!(
                "{rows} output errors against the fit's {}",
                out.len()
            ));
        }
        self.noise.whiten(out);
        Ok(())
    }

    /// The fit's output errors in its order: the weighed heights of every flight, then, with a
    /// speed weight, the logged speeds of every flight that has them.
    fn output_rows(&self) -> impl Iterator<Item = OutputRow> + '_ {
        let heights = self.group.iter().enumerate().flat_map(|(flight, p)| {
            p.exp
                .weight
                .iter()
                .enumerate()
                .filter(|(_, w)| **w > 0.0)
                .map(move |(sample, &weight)| OutputRow {
                    flight,
                    speed: false,
                    sample,
                    weight,
                })
        });
        let speeds = self.speed_weight.into_iter().flat_map(move |weight| {
            self.group
                .iter()
                .enumerate()
                .filter(|(_, p)| p.speed.is_some())
                .flat_map(move |(flight, p)| {
                    (0..p.exp.time.len()).map(move |sample| OutputRow {
                        flight,
                        speed: true,
                        sample,
                        weight,
                    })
                })
        });
        heights.chain(speeds)
    }

    /// The Gauss–Newton step from θ̂ for a change of the data, −(JᵀJ)⁻¹Jᵀ·L·δr.
    pub(super) fn step(&self, change: &[(Vec<f64>, Vec<f64>)]) -> Result<Vec<f64>, String> {
        let mut dr = vec![0.0; self.m.ncols()];
        self.residual_change(change, &mut dr)?;
        Ok((0..self.m.nrows())
            .map(|i| -(0..dr.len()).map(|k| self.m[(i, k)] * dr[k]).sum::<f64>())
            .collect())
    }

    /// Each parameter's Gauss–Newton step ([`Self::step`]) as a linear function of every
    /// noise sample of every flight, from one backward pass of each flight's loop per
    /// parameter ([`loop_sim::NoiseResponse::adjoint`]): δθᵢ = Σ_l (Lᵀ·Mᵢᵀ)_l·w_l·δy_l
    /// over the output errors l (M = (JᵀJ)⁻¹Jᵀ, L the noise model's whitening, w_l the row's
    /// weight, δy_l the data's change there), and the data's change is the loop's response to
    /// the noise plus the noise as logged.
    fn step_gradients(&self) -> Result<StepGradients, String> {
        let p = self.m.nrows();
        let mut gradients = Vec::with_capacity(p);
        for i in 0..p {
            let mut y: Vec<f64> = (0..self.m.ncols()).map(|l| self.m[(i, l)]).collect();
            self.noise.whiten_transpose(&mut y);
            // The weights on each flight's heights and logged speeds, laid out as the output
            // errors are.
            let mut seeds: Vec<(Vec<f64>, Vec<f64>)> = self
                .group
                .iter()
                .map(|p| (vec![0.0; p.exp.time.len()], vec![0.0; p.exp.time.len()]))
                .collect();
            let mut rows = 0;
            for (l, row) in self.output_rows().enumerate() {
                let yl = *y.get(l).ok_or("more output errors than the fit's")?;
                let (ch, cv) = &mut seeds[row.flight];
                let c = if row.speed { cv } else { ch };
                c[row.sample] = row.weight * yl;
                rows = l + 1;
            }
            if rows != y.len() {
                return Err("fewer output errors than the fit's".into());
            }
            let flights = self
                .flights
                .iter()
                .zip(seeds)
                .map(|(f, (ch, cv))| {
                    let (through_h, acted) = f.response.adjoint(&ch, &cv);
                    NoiseGradient {
                        height: through_h.iter().zip(&ch).map(|(g, c)| g + c).collect(),
                        logged: cv,
                        acted,
                    }
                })
                .collect();
            gradients.push(flights);
        }
        Ok(StepGradients(gradients))
    }

    /// The covariance of the step under white noise at the levels read off the fit, summed
    /// exactly over every noise sample: Σ = Σₖ σ²·gₖgₖᵀ over each noise's gradient g
    /// ([`Self::step_gradients`]), what draws of it estimate (200 draws of signs had a Monte
    /// Carlo error of about 5 % on each standard error). With the loop acting on a share β²
    /// of the logged speed error's variance, that error is the sum of the part the loop acts
    /// on and an independent part of its own (a second reading's): the acted part is
    /// β²·n + β·√(1 − β²)·z, with n the logged error and z an independent error, whose
    /// variance is β²σ² and whose covariance with n is β²σ² too. A flight's disturbance read
    /// off its heights ([`Flight::disturbance`]) is white noise at its level beside it, that
    /// the loop acts on and the logged speed does not hold.
    fn covariance(&self, g: &StepGradients, speed_fed_back: f64) -> Mat<f64> {
        let b2 = speed_fed_back * speed_fed_back;
        let own2 = b2 * (1.0 - b2).max(0.0);
        let p = g.0.len();
        let mut c = Mat::<f64>::zeros(p, p);
        for (e, f) in self.flights.iter().enumerate() {
            let (sh2, sv2) = (f.sigma_h.powi(2), f.sigma_v.unwrap_or(0.0).powi(2));
            let sd2 = f.disturbance.map_or(0.0, |d| d.0 * d.0);
            // The logged speed's error moves the step directly and, by β², through the loop.
            let logged: Vec<Vec<f64>> = (0..p)
                .map(|i| {
                    let gi = &g.0[i][e];
                    gi.logged
                        .iter()
                        .zip(&gi.acted)
                        .map(|(l, a)| l + b2 * a)
                        .collect()
                })
                .collect();
            for i in 0..p {
                for j in 0..=i {
                    let (gi, gj) = (&g.0[i][e], &g.0[j][e]);
                    let v = sh2 * dot(&gi.height, &gj.height)
                        + sv2 * dot(&logged[i], &logged[j])
                        + (sv2 * own2 + sd2) * dot(&gi.acted, &gj.acted);
                    c[(i, j)] += v;
                    if j < i {
                        c[(j, i)] += v;
                    }
                }
            }
        }
        c
    }

    /// Each parameter's variance from flight `e`'s disturbance read off its heights alone
    /// (zeros without one).
    fn disturbance_variances(&self, g: &StepGradients, e: usize) -> Vec<f64> {
        let sd2 = self.flights[e].disturbance.map_or(0.0, |d| d.0 * d.0);
        g.0.iter()
            .map(|gi| sd2 * dot(&gi[e].acted, &gi[e].acted))
            .collect()
    }

    /// Each parameter's variance from flight `e`'s speed noise alone, at its level, the loop
    /// acting on all of it.
    fn speed_variances(&self, g: &StepGradients, e: usize) -> Vec<f64> {
        let sv2 = self.flights[e].sigma_v.unwrap_or(0.0).powi(2);
        g.0.iter()
            .map(|gi| {
                let gi = &gi[e];
                sv2 * gi
                    .logged
                    .iter()
                    .zip(&gi.acted)
                    .map(|(l, a)| (l + a).powi(2))
                    .sum::<f64>()
            })
            .collect()
    }

    /// No noise at all on any flight's samples: a reading left as it was.
    fn silence(&self) -> Vec<Vec<f64>> {
        self.group
            .iter()
            .map(|p| vec![0.0; p.exp.time.len()])
            .collect()
    }
}

/// One of a fit's output errors ([`FedBackMap::output_rows`]): a flight's height or logged
/// speed at one sample, and its weight.
struct OutputRow {
    flight: usize,
    speed: bool,
    sample: usize,
    weight: f64,
}

/// [`FedBackMap::step_gradients`]: per parameter, per flight.
struct StepGradients(Vec<Vec<NoiseGradient>>);

/// A parameter's step's gradient by one flight's noise samples: by the altimeter's error
/// (through the loop and as logged), by the logged speed's own error (as logged) and by the
/// speed error the loop acts on.
struct NoiseGradient {
    height: Vec<f64>,
    logged: Vec<f64>,
    acted: Vec<f64>,
}

/// A flight's heights change's autocovariance at each of `lags`, over the pairs of samples the
/// fit both weighs.
/// `pairs` is [`Lags::new`]'s count of those pairs at each lag.
fn autocovariance(dh: &[f64], weight: &[f64], lags: &[usize], pairs: &[f64]) -> Vec<f64> {
    // The weighted values, 0 where the weight is (those samples and their pairs left out):
    // each lag's sum is then a dot product, which vectorises (with the samples and their pairs
    // tested one by one, this took some four fifths of a heights-only fit at 4 000 samples).
    let n = dh.len().min(weight.len());
    let x: Vec<f64> = dh[..n]
        .iter()
        .zip(&weight[..n])
        .map(|(d, w)| if *w > 0.0 { w * d } else { 0.0 })
        .collect();
    lags.iter()
        .zip(pairs)
        .map(|(&l, &count)| {
            if l < n && count > 0.0 {
                dot(&x[l..], &x[..n - l]) / count
            } else {
                0.0
            }
        })
        .collect()
}

/// The lags a flight's heights' autocovariance is read at, with the number of pairs of samples
/// the fit both weighs at each (the same for every draw flown on the flight's samples).
struct Lags {
    at: Vec<usize>,
    pairs: Vec<f64>,
}

impl Lags {
    fn new(weight: &[f64], at: Vec<usize>) -> Self {
        let n = weight.len();
        let on: Vec<f64> = weight
            .iter()
            .map(|w| if *w > 0.0 { 1.0 } else { 0.0 })
            .collect();
        let pairs = at
            .iter()
            .map(|&l| {
                if l < n {
                    dot(&on[l..], &on[..n - l])
                } else {
                    0.0
                }
            })
            .collect();
        Self { at, pairs }
    }
}

/// The lags [`FedBackMap::read_speed_off_heights`] looks at over a window of `n` samples: from 1
/// to a third of the window, at most [`SHAPE_LAGS`] of them evenly strided, so that the cost is
/// linear in the window's length.
fn shape_lags(n: usize) -> Vec<usize> {
    let last = n / 3;
    let stride = last.div_ceil(SHAPE_LAGS).max(1);
    (1..=last).step_by(stride).collect()
}

/// At most this many lags of the heights' autocovariance are read ([`shape_lags`]).
const SHAPE_LAGS: usize = 128;

/// The least squares of d ≈ a·v over a ≥ 0: the variance a of a component of shape v in the
/// autocovariances d.
fn shape_variance(d: &[f64], v: &[f64]) -> f64 {
    let vv: f64 = v.iter().map(|x| x * x).sum();
    let dv: f64 = d.iter().zip(v).map(|(a, b)| a * b).sum();
    if vv > 0.0 {
        (dv / vv).max(0.0)
    } else {
        0.0
    }
}

impl FedBackMap<'_> {
    /// The level of the speed noise the loop acts on, for each flight whose speed is not
    /// logged (t, h_ref and h alone, as the kit logs them), read off its heights' residuals.
    /// The controller's speed noise reaches the heights only through the loop, as white force
    /// noise does: a smooth component whose autocovariance has the shape of the fitted loop's
    /// response to white speed noise, refitted (the fit's residuals have lost what its
    /// parameters absorb). The heights' autocovariances at lags 1 to L (lag 0 holds the
    /// altimeter's white noise, whose level is read apart), less the altimeter's noise fed
    /// back, are fitted as that shape times σ_v² (least squares, σ_v² ≥ 0). L is three times
    /// the lag where the shape falls under a tenth of its start, at least 10 lags and at most a
    /// third of the samples, read at most 128 lags ([`shape_lags`]: strided over long windows,
    /// where the shape is smooth from lag to lag). The shapes come from 128 draws of each noise
    /// through the fitted loop. Slower disturbances (a drift, gusts, the drone's unmodelled
    /// dynamics) are read as speed noise too where their autocovariance overlaps the shape: the
    /// wider reading. (A constant beside the shape, for them, was tried: held ≥ 0 it takes the
    /// long lags' positive scatter and not their negative, and read the level 15–30 % low on
    /// simulated flights.) Each reading's degrees of freedom come from reading the heights of
    /// 32 further draws flown at the levels read, a parametric bootstrap of the estimator.
    fn read_speed_off_heights(&mut self) -> Result<(), String> {
        let shapes = self.take_shapes()?;
        for e in 0..self.group.len() {
            if self.group[e].speed.is_some() {
                continue;
            }
            let Some((variance, dof)) = self.read_level(&shapes, e, 0.0)? else {
                continue;
            };
            let f = &mut self.flights[e];
            f.sigma_v = (variance > 0.0).then_some(variance.sqrt());
            f.speed_from_heights = true;
            f.speed_dof = dof;
        }
        self.shapes = Some(shapes);
        Ok(())
    }

    /// With a speed logged, a disturbance the logged speed does not hold (a gust, a slower
    /// drift of the drone's own loop) reaches the heights through the loop as speed noise
    /// does, with the same shape: its level is read off the heights' residuals as a speed not
    /// logged is ([`Self::read_speed_off_heights`]), less the logged speed's own noise fed
    /// back, and flown beside it as noise the loop acts on but the logged speed does not hold.
    /// Read only where the heights' residuals are above every draw of the noise fed back
    /// ([`SpeedChoice::beyond_noise`]): over 300 simulated flights per kp with a gust force of
    /// 0.01 N (1 s) and the speed logged, the intervals without it covered kd 75–85 % and the
    /// mass 84–89 % (README).
    fn read_disturbance_off_heights(&mut self) -> Result<(), String> {
        let shapes = self.take_shapes()?;
        for e in 0..self.group.len() {
            let Some(sigma_v) = self.flights[e].sigma_v else {
                continue;
            };
            if self.group[e].speed.is_none() || self.flights[e].speed_from_heights {
                continue;
            }
            let Some((variance, dof)) = self.read_level(&shapes, e, sigma_v * sigma_v)? else {
                continue;
            };
            self.flights[e].disturbance = (variance > 0.0).then(|| (variance.sqrt(), dof));
        }
        self.shapes = Some(shapes);
        Ok(())
    }

    /// The shapes of [`Self::level_shapes`], made by the first reading and kept by it for the
    /// next: they depend on the fit alone, not on the levels read (their draws are of the
    /// altimeter's noise at its level and of unit speed noise), so a joint fit that reads both
    /// a speed not logged and a disturbance makes them once.
    fn take_shapes(&mut self) -> Result<LevelShapes, String> {
        match self.shapes.take() {
            Some(shapes) => Ok(shapes),
            None => self.level_shapes(),
        }
    }

    /// The shapes [`Self::read_level`] reads a level by.
    fn level_shapes(&self) -> Result<LevelShapes, String> {
        // The shapes are common to every flight's reading, so their Monte Carlo error is a
        // bias: from 32 draws the level read over 100 simulated flights per kp moved by ±10 %
        // with the draws' seeds (0.0172-0.0212 m/s for 0.02), from 128 by under 1 %
        // (0.0196-0.0209), for about 25 ms more per fit when each lag was summed pair by pair.
        const SHAPE_DRAWS: u64 = 128;
        const DRAWS: u64 = 32;
        let lags: Vec<Lags> = self
            .group
            .iter()
            .map(|p| Lags::new(&p.exp.weight, shape_lags(p.exp.time.len())))
            .collect();
        let mut alt: Vec<Vec<f64>> = lags.iter().map(|l| vec![0.0; l.at.len()]).collect();
        let mut speed = alt.clone();
        let zeros = self.silence();
        // Draws `draws` of `set`: each one's refitted heights changes, altimeter and speed (at
        // unit level) apart, per flight, flown together ([`Self::flown_many`]); the two sets of
        // draws are independent.
        let draw_pairs = |set: u64,
                          draws: std::ops::Range<u64>|
         -> Result<Vec<(Changes, Changes)>, String> {
            let noise: Vec<Draw> = draws
                .map(|draw| {
                    let (nh, _) = self.noise_draw(set + draw, 1.0, 0.0);
                    let mut rng = Rng::new((0x5bee_d0ff + set) ^ draw.wrapping_mul(0x9E37_79B9));
                    let unit: Vec<Vec<f64>> = self
                        .group
                        .iter()
                        .map(|p| rng.signs(p.exp.time.len(), 1.0))
                        .collect();
                    (nh, unit)
                })
                .collect();
            // With the loop acting on all of the speed's error, as data_change(…, 1.0).
            let flown: Vec<[&[Vec<f64>]; 3]> = noise
                .iter()
                .flat_map(|(nh, unit)| {
                    [
                        [&nh[..], &zeros[..], &zeros[..]],
                        [&zeros[..], &unit[..], &unit[..]],
                    ]
                })
                .collect();
            let mut changes = self
                .flown_many(&flown)
                .into_iter()
                .map(|c| self.refitted(&c));
            let mut pairs = Vec::with_capacity(noise.len());
            while let (Some(a), Some(v)) = (changes.next(), changes.next()) {
                pairs.push((a?, v?));
            }
            Ok(pairs)
        };
        // In blocks of draws, so that what is held at once stays small on long windows.
        const BLOCK: u64 = 16;
        for from in (0..SHAPE_DRAWS).step_by(BLOCK as usize) {
            for (a, v) in draw_pairs(3_000, from..(from + BLOCK).min(SHAPE_DRAWS))? {
                for (e, p) in self.group.iter().enumerate() {
                    for (mean, heights) in [(&mut alt[e], &a[e].0), (&mut speed[e], &v[e].0)] {
                        let acv =
                            autocovariance(heights, &p.exp.weight, &lags[e].at, &lags[e].pairs);
                        for (sum, x) in mean.iter_mut().zip(acv) {
                            *sum += x / SHAPE_DRAWS as f64;
                        }
                    }
                }
            }
        }
        // The reading's own scatter comes from draws apart from those the shapes were averaged
        // over: re-read, those draws fit the shapes they made, and (32 of them, over 150
        // simulated flights per kp) gave about twice the degrees of freedom the flights'
        // readings showed.
        let mut kept: Vec<Vec<(Vec<f64>, Vec<f64>)>> = vec![Vec::new(); self.group.len()];
        for (a, v) in draw_pairs(7_000, 0..DRAWS)? {
            for (e, (a, v)) in a.into_iter().zip(v).enumerate() {
                kept[e].push((a.0, v.0));
            }
        }
        Ok(LevelShapes {
            lags,
            alt,
            speed,
            kept,
        })
    }

    /// The variance of white speed noise, beyond `known` (that of the logged speed's own
    /// noise, 0 where none is logged), whose refitted response's autocovariance best accounts
    /// for flight `e`'s heights' residuals' autocovariance less the altimeter's noise fed
    /// back, at lags 1 to three times the lag where that shape has fallen to a tenth (least
    /// squares, the variance ≥ 0); with the degrees of freedom of that reading, 2·V²/var(V̂),
    /// from re-reading draws flown at the levels read (a parametric bootstrap of the
    /// estimator). None where the flight has no shape to read by.
    fn read_level(
        &self,
        shapes: &LevelShapes,
        e: usize,
        known: f64,
    ) -> Result<Option<(f64, Option<f64>)>, String> {
        let (lags, alt, speed) = (&shapes.lags[e], &shapes.alt[e], &shapes.speed[e]);
        if speed.is_empty() {
            return Ok(None);
        }
        let start = speed[0];
        let fall = speed
            .iter()
            .position(|&x| x < 0.1 * start)
            .unwrap_or(speed.len());
        let l = (3 * fall).clamp(10.min(speed.len()), speed.len());
        let w = &self.group[e].exp.weight;
        let read = |heights: &[f64]| -> f64 {
            let d: Vec<f64> = autocovariance(heights, w, &lags.at[..l], &lags.pairs[..l])
                .iter()
                .zip(alt)
                .map(|(o, a)| o - a)
                .collect();
            shape_variance(&d, &speed[..l]) - known
        };
        let variance = read(&self.flights[e].observed.0);
        if !variance.is_finite() {
            return Err("the heights' autocovariance is not finite".into());
        }
        let variance = variance.max(0.0);
        // The reading's own scatter: the same reading of each (independent) draw's heights
        // flown at the levels read (the altimeter's and this one), a parametric bootstrap of
        // the estimator; its degrees of freedom 2·(σ_v²)²/var(σ̂_v²), as of a χ² variance.
        let sigma = (known + variance).sqrt();
        let again: Vec<f64> = shapes.kept[e]
            .iter()
            .map(|(a, v)| {
                let x: Vec<f64> = a.iter().zip(v).map(|(a, v)| a + sigma * v).collect();
                read(&x)
            })
            .collect();
        let mean = again.iter().sum::<f64>() / again.len() as f64;
        let spread =
            again.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (again.len() - 1) as f64;
        let dof = (variance > 0.0 && spread > 0.0)
            .then(|| 2.0 * variance * variance / spread)
            .filter(|d| d.is_finite());
        Ok(Some((variance, dof)))
    }

    /// The data's change from the fitted loop's noise-free response, as [`Self::data_changes`]
    /// lays it out (zeros for a speed not logged).
    fn observed_change(&self) -> Changes {
        self.flights
            .iter()
            .map(|f| {
                let v = if f.observed.1.is_empty() {
                    vec![0.0; f.observed.0.len()]
                } else {
                    f.observed.1.clone()
                };
                (f.observed.0.clone(), v)
            })
            .collect()
    }

    /// One draw of each flight's altimeter and speed noise at the levels read off the fit,
    /// scaled by `h` and `v`.
    fn noise_draw(&self, draw: u64, h: f64, v: f64) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let mut rng = Rng::new(0x11ea_b007 ^ draw.wrapping_mul(0x9E37_79B9));
        self.flights
            .iter()
            .zip(self.group)
            .map(|(f, p)| {
                let len = p.exp.time.len();
                (
                    rng.signs(len, h * f.sigma_h),
                    rng.signs(len, v * f.sigma_v.unwrap_or(0.0)),
                )
            })
            .unzip()
    }

    /// The regression coefficient of the heights' change on the loop's response to the speed
    /// change fed back in full: about 1 where the loop acts on the logged speed's error, about
    /// 0 where it does not (each biased by the noise's other paths, which the draws calibrate
    /// in [`Self::speed_fed_back`]). None without a logged speed.
    fn speed_regression(&self, change: &[(Vec<f64>, Vec<f64>)]) -> Option<f64> {
        self.speed_regressions(&[change]).pop().flatten()
    }

    /// [`Self::speed_regression`] of each of many changes, their responses computed together
    /// ([`Self::flown_many`]).
    fn speed_regressions(&self, changes: &[&[(Vec<f64>, Vec<f64>)]]) -> Vec<Option<f64>> {
        let zeros = self.silence();
        let speeds: Vec<Vec<Vec<f64>>> = changes
            .iter()
            .map(|change| {
                self.group
                    .iter()
                    .zip(change.iter())
                    .map(|(p, (_, dv))| {
                        if p.speed.is_some() {
                            dv.clone()
                        } else {
                            vec![0.0; dv.len()]
                        }
                    })
                    .collect()
            })
            .collect();
        let draws: Vec<[&[Vec<f64>]; 3]> = speeds
            .iter()
            .map(|v| [zeros.as_slice(), v.as_slice(), v.as_slice()])
            .collect();
        let responses = self.flown_many(&draws);
        changes
            .iter()
            .zip(&responses)
            .map(|(change, response)| {
                let (mut num, mut den) = (0.0, 0.0);
                for ((p, (dh, _)), (rh, _)) in self.group.iter().zip(change.iter()).zip(response) {
                    for ((w, d), r) in p.exp.weight.iter().zip(dh).zip(rh) {
                        num += w * w * d * r;
                        den += w * w * r * r;
                    }
                }
                (den > 0.0 && num.is_finite()).then(|| num / den)
            })
            .collect()
    }

    /// The data's change from the refitted loop's response: a refit takes the Gauss–Newton
    /// step δθ ([`Self::step`]) and absorbs S·δθ of the change (S the response's derivatives),
    /// as the fit's own residuals have lost what its parameters could absorb.
    fn refitted(&self, change: &[(Vec<f64>, Vec<f64>)]) -> Result<Changes, String> {
        let step = self.step(change)?;
        Ok(change
            .iter()
            .enumerate()
            .map(|(e, (dh, dv))| {
                let mut dh = dh.clone();
                let mut dv = dv.clone();
                for (d, s) in step.iter().zip(&self.sensitivity) {
                    let (sh, sv) = &s[e];
                    dh.iter_mut().zip(sh).for_each(|(x, y)| *x -= d * y);
                    dv.iter_mut().zip(sv).for_each(|(x, y)| *x -= d * y);
                }
                (dh, dv)
            })
            .collect())
    }

    /// The mean heights' sum of squares over `draws` draws of the altimeter's noise fed back,
    /// each refitted: what the noise explains of the fit's own.
    fn heights_draws_sse(&self, draws: u64) -> Result<f64, String> {
        let noise: Vec<Draw> = (0..draws)
            .map(|draw| self.noise_draw(1_000 + draw, 1.0, 1.0))
            .collect();
        let mut sse = 0.0;
        for change in self.data_changes(&noise, 1.0) {
            sse += self.change_heights_sse(&self.refitted(&change)?) / draws as f64;
        }
        Ok(sse)
    }

    /// The heights' sum of squares of a data change, over the rows the fit weighs.
    fn change_heights_sse(&self, change: &[(Vec<f64>, Vec<f64>)]) -> f64 {
        self.group
            .iter()
            .zip(change)
            .map(|(p, (dh, _))| {
                p.exp
                    .weight
                    .iter()
                    .zip(dh)
                    .filter(|(w, _)| **w > 0.0)
                    .map(|(w, d)| (w * d).powi(2))
                    .sum::<f64>()
            })
            .sum()
    }

    /// Whether the loop acts on the logged speed's error, β = 1 (the drone's own estimate
    /// is logged, as the lab report's loop has it), or not, β = 0 (the logged speed is a
    /// separate reading and the loop acts on another), or on part of it. What decides is the
    /// heights' regression on the loop's response to the logged speed's errors
    /// ([`Self::speed_regression`]): that response follows each speed error after the loop's
    /// delay where the loop acts on it, and not at all where it does not. The heights' sum of
    /// squares, larger by the speed noise's share where the loop acts on it, does not decide:
    /// it rests on the noise levels being read exactly and on nothing else disturbing the
    /// flight, while the regression, a ratio, is free of their overall scale (its reference
    /// distributions still rest on the levels' ratio, and slow disturbances of the true
    /// speed are in neither). The coefficient's distribution
    /// under each hypothesis comes from draws of both noises through the fitted loop, each
    /// refitted ([`Self::refitted`]: the fit's own residuals have lost what its parameters
    /// absorb), the same draws for both hypotheses. The data's coefficient is scored by each
    /// hypothesis's normal likelihood. β = 1, the wider choice, unless the evidence against
    /// it is strong, a likelihood ratio above [`STRONG_EVIDENCE`] (a flight whose loop does
    /// act on the logged speed reads above that about 3 % of the time at kp 1). Then the loop
    /// may still act on part of the logged error (a reading that adds its own noise to the one
    /// the loop uses), and the sum of squares gives the part: β² is the heights' sum of
    /// squares in excess of what the altimeter's noise explains, over the speed's share,
    /// within 0 and 1 (so a flight whose residuals exceed what even the whole speed error fed
    /// back explains keeps β = 1). `heights_sse` is the fit's own sum of squares over the
    /// heights, `observed` the data's change from the fitted loop's noise-free response.
    fn speed_fed_back(
        &self,
        heights_sse: f64,
        observed: &[(Vec<f64>, Vec<f64>)],
    ) -> Result<SpeedChoice, String> {
        const DRAWS: u64 = 32;
        if self
            .flights
            .iter()
            .all(|f| f.sigma_v.is_none() || f.speed_from_heights)
        {
            // No speed logged (or none whose noise can be read): nothing to choose, and no
            // speed noise to feed back.
            return Ok(SpeedChoice {
                fed_back: 1.0,
                likelihood_ratio: None,
                explained: heights_sse / self.heights_draws_sse(DRAWS)?,
                residuals_exceed: false,
                beyond_noise: false,
            });
        }
        let mut draws: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
        let mut sse = [0.0; 2];
        // The heights' sum of squares of each draw with the loop acting on all of the speed.
        let mut acting_sse = Vec::with_capacity(DRAWS as usize);
        // In blocks of draws flown together ([`Self::flown_many`]), so that what is held at
        // once stays small on long windows; the same draws for both hypotheses.
        const BLOCK: u64 = 16;
        for from in (0..DRAWS).step_by(BLOCK as usize) {
            let noise: Vec<Draw> = (from..(from + BLOCK).min(DRAWS))
                .map(|draw| self.noise_draw(1_000 + draw, 1.0, 1.0))
                .collect();
            for (beta, out) in draws.iter_mut().enumerate() {
                let changes = self
                    .data_changes(&noise, beta as f64)
                    .iter()
                    .map(|change| self.refitted(change))
                    .collect::<Result<Vec<_>, _>>()?;
                let slices: Vec<&[(Vec<f64>, Vec<f64>)]> = changes.iter().map(|c| &c[..]).collect();
                for (change, regression) in changes.iter().zip(self.speed_regressions(&slices)) {
                    let one = self.change_heights_sse(change);
                    sse[beta] += one / DRAWS as f64;
                    if beta == 1 {
                        acting_sse.push(one);
                    }
                    out.extend(regression);
                }
            }
        }
        if !sse.iter().all(|s| s.is_finite()) {
            return Err("the noise's response is not finite".into());
        }
        let acts = |likelihood_ratio: Option<f64>| SpeedChoice {
            fed_back: 1.0,
            likelihood_ratio,
            explained: heights_sse / sse[1],
            residuals_exceed: false,
            beyond_noise: above_every_draw(heights_sse, &acting_sse),
        };
        let Some(c) = self.speed_regression(observed) else {
            return Ok(acts(None));
        };
        if draws[0].len() < 4 || draws[1].len() < 4 || heights_sse.is_nan() || heights_sse <= 0.0 {
            return Ok(acts(None));
        }
        let log_likelihood = |d: &[f64]| -> f64 {
            let n = d.len() as f64;
            let m = d.iter().sum::<f64>() / n;
            let sd = (d.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0))
                .sqrt()
                .max(1e-12);
            -sd.ln() - 0.5 * ((c - m) / sd).powi(2)
        };
        let ratio = (log_likelihood(&draws[0]) - log_likelihood(&draws[1])).exp();
        if ratio > STRONG_EVIDENCE && sse[1] > sse[0] {
            // Not the whole logged error: the share the loop does act on is read off the
            // heights' residuals in excess of the altimeter's noise fed back (all of the
            // excess counted as speed noise fed back, the wider reading). Where a share is
            // read the noise explains the residuals exactly by construction, so the ratio
            // reported is that to the altimeter's noise alone.
            let share = ((heights_sse - sse[0]) / (sse[1] - sse[0])).clamp(0.0, 1.0);
            Ok(SpeedChoice {
                fed_back: share.sqrt(),
                likelihood_ratio: Some(ratio),
                explained: if share < 1.0 {
                    heights_sse / sse[0]
                } else {
                    heights_sse / sse[1]
                },
                residuals_exceed: share >= 1.0,
                beyond_noise: share >= 1.0 && above_every_draw(heights_sse, &acting_sse),
            })
        } else {
            Ok(acts(Some(ratio)))
        }
    }
}

/// [`FedBackMap::speed_fed_back`]'s choice.
struct SpeedChoice {
    fed_back: f64,
    /// The data's likelihood with the loop not acting on the logged speed over that with it
    /// acting (None: no logged speed, or too few draws to tell).
    likelihood_ratio: Option<f64>,
    /// The heights' observed sum of squares over the one the noise explains (with a share
    /// read off it, over the altimeter's noise alone).
    explained: f64,
    /// The evidence was strong but the heights' residuals exceed what even the whole speed
    /// error fed back explains, so all of it was kept.
    residuals_exceed: bool,
    /// The heights' sum of squares is above that of every draw of the noise fed back (32: a
    /// Monte Carlo p-value of 1/33 were the levels known; read off the residuals, on 1 200
    /// simulated flights whose noise is all there is it fired on 8 %): something the draws do
    /// not hold (wind, a slower disturbance) adds to the residuals, and the fed-back
    /// intervals alone would not cover it. Never with a share of the speed read off the
    /// residuals' excess, which the noise then explains by construction.
    beyond_noise: bool,
}

/// Whether `observed` is above every one of `draws`.
fn above_every_draw(observed: f64, draws: &[f64]) -> bool {
    !draws.is_empty() && draws.iter().all(|d| observed > *d)
}

/// The parametric bootstrap above, linearised: each draw's refit is replaced by the
/// Gauss–Newton step it would take from θ̂, δθ = −(JᵀJ)⁻¹Jᵀ·L·δr, with J the prediction errors'
/// Jacobian at θ̂, L the fit's noise model and δr the output errors the draw's noise leaves at
/// θ̂ (the fitted loop's response to white altimeter and speed noise fed back through the
/// controller, plus the noise itself where it is measured). The covariance of δθ under that
/// noise, summed exactly over its samples ([`FedBackMap::covariance`]), is what the fit's own
/// intervals miss when the residuals are the loop's response to its measurement noise, which
/// no finite AR model whitens. About 140 simulations per flight where a speed is logged (128
/// for the share of the speed's error the loop acts on, and the sensitivities) and a backward
/// pass per parameter for the covariance; without a logged speed some 300 more, to read its
/// level off the heights and its degrees of freedom. A fraction of a fit, so
/// every loop fit with a noise model has it. The noise levels are the bootstrap's (first differences of the residuals, by their
/// median absolute deviation), but for a speed not logged, whose level is read off the heights
/// ([`FedBackMap::read_speed_off_heights`]).
pub(super) fn fed_back_covariance(
    problem: &loop_sim::LoopProblem,
    group: &[Prepared],
    lm: &LmReport,
    noise: &NoiseModel,
    speed_weight: Option<f64>,
) -> Result<FedBack, String> {
    let mut map = FedBackMap::new(problem, group, lm, noise, speed_weight)?;
    let observed = map.observed_change();
    let heights_sse = map.change_heights_sse(&observed);
    let choice = map.speed_fed_back(heights_sse, &observed)?;
    if choice.beyond_noise && choice.fed_back >= 1.0 {
        map.read_disturbance_off_heights()?;
    }
    let gradients = map.step_gradients()?;
    let covariance = map.covariance(&gradients, choice.fed_back);
    // Where speed levels were read off the heights, each is uncertain (its own degrees of
    // freedom ν_e), and so is the variance resting on it: V = V_rest + Σ_e V_e, V_e the part
    // flight e's speed noise carries (summed over its samples alone), the altimeter's part taken as
    // known (its level is read off every sample's difference).
    let mut levels_read: Vec<(Vec<f64>, f64)> = Vec::new();
    for (e, f) in map.flights.iter().enumerate() {
        if let Some(nu) = f.speed_dof {
            levels_read.push((map.speed_variances(&gradients, e), nu));
        }
        if let Some((_, Some(nu))) = f.disturbance {
            levels_read.push((map.disturbance_variances(&gradients, e), nu));
        }
    }
    let t = (!levels_read.is_empty()).then(|| {
        // A level read with under 1 degree of freedom is taken to have 1, as Student's t was
        // (12.7 where it carries all of a variance): below it ν/χ²(ν)'s tail leaves no finite
        // interval, and the fit warns that the level is barely read.
        let nus: Vec<f64> = levels_read.iter().map(|(_, nu)| nu.max(1.0)).collect();
        let pivot = Pivot::new(&nus, 0x9e7_a11ed);
        (0..covariance.nrows())
            .map(|i| {
                let total = covariance[(i, i)];
                let shares: Vec<f64> = levels_read
                    .iter()
                    .map(|(v, _)| {
                        if total > 0.0 {
                            v[i].min(total) / total
                        } else {
                            0.0
                        }
                    })
                    .collect();
                pivot.multiplier(&shares)
            })
            .collect()
    });
    Ok(FedBack {
        covariance,
        sigma_h: map.flights[0].sigma_h,
        sigma_v: map.flights[0].sigma_v,
        speed_from_heights: map.flights[0].speed_from_heights,
        any_speed_from_heights: map.flights.iter().any(|f| f.speed_from_heights),
        speed_dof: map
            .flights
            .iter()
            .flat_map(|f| [f.speed_dof, f.disturbance.and_then(|d| d.1)])
            .flatten()
            .min_by(f64::total_cmp),
        disturbance: map
            .flights
            .iter()
            .filter_map(|f| f.disturbance.map(|d| d.0))
            .max_by(f64::total_cmp),
        t,
        speed_fed_back: choice.fed_back,
        speed_likelihood_ratio: choice.likelihood_ratio,
        residuals_exceed: choice.residuals_exceed,
        beyond_noise: choice.beyond_noise,
        explained: choice.explained,
    })
}

/// Nodes of [`Pivot`]'s quadrature over one level's χ², and draws of each where there are
/// several.
const PIVOT_NODES: usize = 600;
const PIVOT_DRAWS: usize = 20_000;

/// The generalized pivotal quantity of an interval whose variance rests on levels read with few
/// degrees of freedom (Weerahandi, *JASA* 88, 1993; Krishnamoorthy and Mathew, 2009, ch. 1): a
/// parameter's estimated variance V̂ = V_rest + Σ_e V̂_e, V̂_e the part resting on level e, whose
/// reading has ν_e degrees of freedom, so that V_e = V̂_e·ν_e/χ²(ν_e) given the reading. The
/// interval's multiplier h is the 95 % quantile of |Z|·√W, W = V/V̂: the root of
/// E[erf(h/√(2W))] = 0.95, Z integrated exactly and W over χ²(ν_e). With one level (a flight's
/// fit) the expectation is a quadrature over ln χ² (the trapezoid rule on a smooth integrand,
/// within 10⁻⁵ of Student's t where that is exact); with several (a joint fit) it is a mean
/// over draws of each χ², the same draws for every parameter. With one level carrying all the
/// variance the multiplier is Student's t with ν_e degrees of freedom (the identity tested
/// below); with none, 1.96. Welch–Satterthwaite's t, which matches only the first two moments
/// of V̂ and was used before, left the mass's interval too narrow on the flights whose level was
/// read low (README).
struct Pivot {
    /// The weight of each point of the expectation (summing to 1).
    weights: Vec<f64>,
    /// ν_e/χ²(ν_e) at each point, per level.
    inflation: Vec<Vec<f64>>,
}

impl Pivot {
    fn new(nus: &[f64], seed: u64) -> Self {
        if let [nu] = nus {
            return Self::quadrature(*nu);
        }
        let mut rng = Rng::new(seed);
        let inflation = nus
            .iter()
            .map(|&nu| {
                (0..PIVOT_DRAWS)
                    .map(|_| nu / rng.chi_square(nu).max(1e-300))
                    .collect()
            })
            .collect();
        Self {
            weights: vec![1.0 / PIVOT_DRAWS as f64; PIVOT_DRAWS],
            inflation,
        }
    }

    /// The trapezoid rule over y = ln x, x ~ χ²(ν), from x = 10⁻³⁰ (where the density in y,
    /// x^(ν/2)·e^(−x/2), has fallen under 10⁻⁷ for ν ≥ 1) to ν + 60·√(2ν) + 60.
    fn quadrature(nu: f64) -> Self {
        let (lo, hi) = ((1e-30f64).ln(), (nu + 60.0 * (2.0 * nu).sqrt() + 60.0).ln());
        let dy = (hi - lo) / (PIVOT_NODES - 1) as f64;
        let k = 0.5 * nu;
        let ln_norm = -k * std::f64::consts::LN_2 - crate::identify::stats::ln_gamma(k);
        let (mut weights, mut inflation) = (Vec::new(), Vec::new());
        for j in 0..PIVOT_NODES {
            let y = lo + j as f64 * dy;
            let x = y.exp();
            // The density of y: f(x)·x = x^k·e^(−x/2) / (2^k Γ(k)).
            let w = (ln_norm + k * y - 0.5 * x).exp() * dy;
            if w > 1e-300 {
                weights.push(w);
                inflation.push(nu / x);
            }
        }
        let total: f64 = weights.iter().sum();
        weights.iter_mut().for_each(|w| *w /= total);
        Self {
            weights,
            inflation: vec![inflation],
        }
    }

    /// The multiplier for a parameter whose variance has the share `shares[e]` (0 to 1, in
    /// all at most 1) resting on level e.
    fn multiplier(&self, shares: &[f64]) -> f64 {
        if self.weights.is_empty() || shares.iter().all(|s| *s <= 0.0) {
            return Z_975;
        }
        let rest = (1.0 - shares.iter().sum::<f64>()).max(0.0);
        // 1/√(2W) at each point.
        let scale: Vec<f64> = (0..self.weights.len())
            .map(|k| {
                let w = rest
                    + shares
                        .iter()
                        .zip(&self.inflation)
                        .map(|(s, inf)| s * inf[k])
                        .sum::<f64>();
                1.0 / (2.0 * w).sqrt()
            })
            .collect();
        // Newton from below on F(h) = E erf(h·scale) − 0.95, increasing and concave in h > 0,
        // so each step stays under the root and the steps shrink to it.
        let mut h = 0.5;
        for _ in 0..100 {
            let (mut f, mut df) = (-0.95, 0.0);
            for (w, c) in self.weights.iter().zip(&scale) {
                let x = h * c;
                f += w * (1.0 - erfc(x));
                df += w * c * (-x * x).exp();
            }
            df *= std::f64::consts::FRAC_2_SQRT_PI;
            if !(df > 0.0) {
                break;
            }
            let step = -f / df;
            h += step;
            if step.abs() <= 1e-10 * h {
                break;
            }
        }
        h
    }
}

/// The standard normal's 97.5 % quantile.
const Z_975: f64 = 1.959_963_984_540_054;

/// The complementary error function for x ≥ 0, to a relative 1.2·10⁻⁷ (Press et al.,
/// *Numerical Recipes*, 2nd ed., §6.2, erfcc's Chebyshev fit).
fn erfc(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.5 * x);
    let poly = -x * x - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    t * poly.exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_autocovariance_is_the_mean_product_over_the_pairs_both_weighed() {
        // Against the sum written out pair by pair, on 1 000 samples with a fifth of them
        // unweighed (held samples), a NaN height among them (left out with its weight), and
        // lags from 0 past the record's end. Rounding differs only by the order of the sums:
        // 1e-12 of the sum of the products' magnitudes.
        let mut rng = Rng::new(5);
        let n = 1_000;
        let mut dh: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
        let weight: Vec<f64> = (0..n)
            .map(|_| {
                if rng.uniform() < 0.2 {
                    0.0
                } else {
                    0.5 + rng.uniform()
                }
            })
            .collect();
        let held = weight
            .iter()
            .position(|w| *w == 0.0)
            .expect("a held sample");
        dh[held] = f64::NAN;
        let lags = [0, 1, 2, 7, 100, 999, 1_000, 5_000];
        let pairs = Lags::new(&weight, lags.to_vec()).pairs;
        let fast = autocovariance(&dh, &weight, &lags, &pairs);
        for (&l, got) in lags.iter().zip(&fast) {
            let (mut sum, mut size, mut count) = (0.0, 0.0, 0usize);
            for k in l..n {
                if weight[k] > 0.0 && weight[k - l] > 0.0 {
                    let p = weight[k] * dh[k] * weight[k - l] * dh[k - l];
                    sum += p;
                    size += p.abs();
                    count += 1;
                }
            }
            let want = if count > 0 { sum / count as f64 } else { 0.0 };
            let tol = 1e-12 * size / count.max(1) as f64;
            assert!((got - want).abs() <= tol, "lag {l}: {got} against {want}");
        }
    }

    #[test]
    fn the_pivot_is_student_s_t_where_one_level_carries_all_and_normal_where_none_does() {
        // One level: the quadrature, exact to 10⁻⁵.
        for (nu, t) in [
            (1.0, 12.706_204_736),
            (2.0, 4.302_652_730),
            (4.0, 2.776_445_105),
            (10.0, 2.228_138_852),
        ] {
            let m = Pivot::new(&[nu], 7).multiplier(&[1.0]);
            assert!((m / t - 1.0).abs() < 1e-5, "nu {nu}: {m} against t {t}");
        }
        let p = Pivot::new(&[4.0], 7);
        assert_eq!(p.multiplier(&[0.0]), Z_975);
        // A level of very many degrees of freedom is known: the normal's quantile.
        let known = Pivot::new(&[1e6], 7).multiplier(&[1.0]);
        assert!((known / Z_975 - 1.0).abs() < 1e-3, "{known}");
        // Several levels: the draws, within 3 % of t where one of them carries all (their
        // Monte Carlo error about 1 % at ν = 4), and the quadrature where it is alone.
        let both = Pivot::new(&[4.0, 10.0], 7);
        assert!((both.multiplier(&[1.0, 0.0]) / 2.776_445_105 - 1.0).abs() < 0.03);
        assert!((both.multiplier(&[0.0, 1.0]) / 2.228_138_852 - 1.0).abs() < 0.03);
        // Between the two, and growing with the share.
        let (a, b) = (p.multiplier(&[0.3]), p.multiplier(&[0.7]));
        assert!(1.9 < a && a < b && b < 2.9, "{a} {b}");
        // Two levels of 4 degrees of freedom with half each are better read than one with all.
        let two = Pivot::new(&[4.0, 4.0], 7).multiplier(&[0.5, 0.5]);
        assert!(two < 2.776 && two > 1.96, "{two}");
    }

    #[test]
    fn erfc_is_the_normal_s_tail() {
        // 2·(1 − Φ(x√2)) at known quantiles: erfc(1.959964/√2) = 0.05, erfc(2.575829/√2) =
        // 0.01, erfc(0) = 1; and erfc(1) = 0.157299207050285.
        let r = std::f64::consts::SQRT_2;
        for (x, v) in [
            (0.0, 1.0),
            (Z_975 / r, 0.05),
            (2.575_829_303_548_901 / r, 0.01),
            (1.0, 0.157_299_207_050_285),
        ] {
            assert!(
                (erfc(x) / v - 1.0).abs() < 2e-7,
                "{x}: {} against {v}",
                erfc(x)
            );
        }
    }

    #[test]
    fn chi_square_draws_have_its_mean_and_variance() {
        // Mean ν and variance 2ν. Over n = 40 000 draws the mean's error is √(2ν/n) and the
        // sample variance's √((μ₄ − σ⁴)/n), μ₄ = σ⁴(3 + 12/ν) for χ²: held within 5 of each.
        for nu in [0.3, 1.0, 2.5, 7.0] {
            let mut rng = Rng::new(3);
            let x: Vec<f64> = (0..40_000).map(|_| rng.chi_square(nu)).collect();
            let n = x.len() as f64;
            let mean = x.iter().sum::<f64>() / n;
            let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
            assert!(x.iter().all(|v| *v > 0.0 && v.is_finite()));
            let se_mean = (2.0 * nu / n).sqrt();
            assert!((mean - nu).abs() < 5.0 * se_mean, "nu {nu}: mean {mean}");
            let se_var = (2.0 * nu).powi(2) * ((2.0 + 12.0 / nu) / n).sqrt();
            assert!(
                (var - 2.0 * nu).abs() < 5.0 * se_var,
                "nu {nu}: variance {var}"
            );
        }
    }
}
