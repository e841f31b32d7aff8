//! Monte Carlo checks of the height fits over many simulated whole flights: how often the 95 %
//! intervals cover the truth, the estimates' bias and RMSE, and the Cramér–Rao bound they are
//! held against. The reduced form runs in the tests; `cargo run --release --example coverage`
//! runs the full one (its figures are in the README).
//!
//! The Cramér–Rao bound is that of the loop's parameters when the noise spectrum is known
//! (a Box–Jenkins bound: the noise model parametrised apart from the plant), I = Jᵀ Σ⁻¹ J at
//! the true parameters, J the sensitivity of the simulated heights and speeds and Σ the
//! covariance of the output errors at the truth. Σ is read off the same flights: the
//! auto- and cross-covariances of the height and speed errors by lag, pooled over the flights
//! and over the whole sampling grid (the logs are simulated again without held samples, which
//! leaves every random draw as it was), then evaluated at the lags between the samples the fit
//! uses. For logs without the speed (`heights_only`) J and Σ are the heights' alone: the bound
//! of what those logs hold.

use crate::identify::height::loop_sim::{simulate_loop_states, LoopProblem};
use crate::identify::height::HeightStructure;
use crate::identify::lm::{jacobian, Residuals};
use crate::identify::{self, DelayOption, Experiment, HeightOptions, NoiseKind};
use crate::log::FlightLog;
use crate::synth::{flight_log, FlightTruth, Table};
use faer::linalg::solvers::Solve;
use faer::Mat;
use serde::Serialize;

/// One parameter's figures at one kp.
#[derive(Debug, Clone, Serialize)]
pub struct CoverageRow {
    pub kp: f64,
    pub flights: usize,
    pub parameter: String,
    pub truth: f64,
    /// Fraction of the flights whose 95 % interval holds the truth.
    pub coverage: f64,
    pub bias: f64,
    pub rmse: f64,
    /// Mean of the reported standard errors.
    pub mean_std_error: f64,
    /// The Cramér–Rao bound on the standard deviation (module docs).
    pub crb: f64,
    /// How many of the fits estimated their windows' start (`initial: estimate`) rather than
    /// taking the loop at rest there.
    pub started: usize,
}

/// The step flown at each kp: the largest under the 1 m/s speed limit with a 20 % margin,
/// at most 0.5 m.
pub fn step_for(kp: f64) -> f64 {
    (0.8 / kp).min(0.5)
}

fn log_of(t: &Table, name: &str) -> FlightLog {
    let csv = t.to_csv();
    FlightLog::from_csv(name, csv.as_bytes(), "t").expect("simulated logs are valid")
}

impl CoverageRow {
    /// The figures of `estimates` (each value, 95 % interval and standard error) against the
    /// `truth`, with the bound `crb`.
    fn of(kp: f64, parameter: &str, truth: f64, estimates: &[Estimate], crb: f64) -> Self {
        let n = estimates.len().max(1) as f64;
        let mean = |f: &dyn Fn(&Estimate) -> f64| estimates.iter().map(f).sum::<f64>() / n;
        let covers = |(_, ci, _): &Estimate| ci[0] <= truth && truth <= ci[1];
        Self {
            kp,
            flights: estimates.len(),
            parameter: parameter.into(),
            truth,
            coverage: estimates.iter().filter(|e| covers(e)).count() as f64 / n,
            bias: mean(&|(v, _, _)| v - truth),
            rmse: mean(&|(v, _, _)| (v - truth).powi(2)).sqrt(),
            mean_std_error: mean(&|(_, _, s)| *s),
            crb,
            started: 0,
        }
    }
}

/// One fit's estimate of a parameter: its value, 95 % interval and standard error.
type Estimate = (f64, [f64; 2], f64);

/// Fits `structure` (default settings otherwise) to `flights` flights at each kp, with
/// the given noise model, and gathers the figures for m, kd and the delay.
pub fn height_coverage(
    kps: &[f64],
    flights: usize,
    structure: HeightStructure,
    noise: NoiseKind,
    seed0: u64,
) -> Vec<CoverageRow> {
    height_coverage_of(kps, flights, structure, noise, 0, seed0, World::LAB)
}

/// What the simulated flights of [`height_coverage_of`] log and what else acts on them.
#[derive(Debug, Clone, Copy)]
pub struct World {
    /// The command and the speed left out of the logs (as the real kit's logs are: t, h_ref
    /// and h alone).
    pub heights_only: bool,
    /// A gust force (N, its standard deviation) of correlation time `gust_tau_s`, which no
    /// fit models: 0 for the lab's world, white measurement noise fed back and nothing else.
    pub gust_std_n: f64,
    pub gust_tau_s: f64,
}

impl World {
    /// The lab's flights, the speed logged, no gusts.
    pub const LAB: Self = Self {
        heights_only: false,
        gust_std_n: 0.0,
        gust_tau_s: 1.0,
    };
    /// The kit's logs: heights alone, no gusts.
    pub const HEIGHTS_ONLY: Self = Self {
        heights_only: true,
        ..Self::LAB
    };

    /// The lab's flight at `kp` (its step from [`step_for`]) flown in this world.
    fn truth(&self, kp: f64, seed: u64) -> FlightTruth {
        FlightTruth {
            gust_std_n: self.gust_std_n,
            gust_tau_s: self.gust_tau_s,
            ..FlightTruth::lab(kp, step_for(kp), seed)
        }
    }

    /// The log of `truth`'s flight, with what this world's logs record.
    fn log(&self, truth: &FlightTruth) -> FlightLog {
        let table = flight_log(truth);
        let table = if self.heights_only {
            table.heights_only()
        } else {
            table
        };
        log_of(&table, "flight.csv")
    }
}

/// [`height_coverage`] with `bootstrap` refits widening each loop fit's intervals, in `world`.
pub fn height_coverage_of(
    kps: &[f64],
    flights: usize,
    structure: HeightStructure,
    noise: NoiseKind,
    bootstrap: usize,
    seed0: u64,
    world: World,
) -> Vec<CoverageRow> {
    let mut rows = Vec::new();
    for (ik, &kp) in kps.iter().enumerate() {
        let names = ["mass_kg", "kd", "delay_s"];
        let mut est: Vec<Vec<Estimate>> = vec![Vec::new(); 3];
        let mut crb_flights = Vec::new();
        let mut truth0 = None;
        let mut started = 0;
        for f in 0..flights {
            let seed = seed0 + 1000 * ik as u64 + f as u64;
            let truth = world.truth(kp, seed);
            let log = world.log(&truth);
            let opts = HeightOptions {
                kp: vec![kp],
                structure,
                noise,
                bootstrap,
                ..Default::default()
            };
            let Ok(mut fits) = identify::fit_height(std::slice::from_ref(&log), &opts) else {
                continue;
            };
            let fit = fits.remove(0);
            started += usize::from(fit.initial == identify::InitialCondition::Estimate);
            for (i, n) in names.iter().enumerate() {
                if let Some(p) = fit.param(n) {
                    est[i].push((p.value, p.ci95, p.std_error));
                }
            }
            crb_flights.push((truth.clone(), fit.window[0]));
            truth0.get_or_insert(truth);
        }
        let Some(truth) = truth0 else { continue };
        let crb = cramer_rao(&crb_flights, world.heights_only);
        let values = [truth.mass_kg, truth.kd, truth.delay_s];
        for i in 0..3 {
            let bound = crb.as_ref().map_or(f64::NAN, |c| c[i]);
            rows.push(CoverageRow {
                started,
                ..CoverageRow::of(kp, names[i], values[i], &est[i], bound)
            });
        }
    }
    rows
}

/// The joint loop fit's shared mass over `sets` sets of one flight at each kp (the flights of
/// [`height_coverage_of`] with the same `seed0`: set s is its flight s at every kp), sharing m
/// alone (the default), in `world` (the command and speed left out, a gust). One row, its
/// `kp` the first of `kps`; its bound combines the flights' (m is shared and the rest is per
/// flight, so the joint information about m is the sum of the flights' own).
pub fn joint_mass_coverage(
    kps: &[f64],
    sets: usize,
    seed0: u64,
    world: World,
) -> Option<CoverageRow> {
    let mut est = Vec::new();
    let mut per_kp: Vec<Vec<(FlightTruth, [f64; 2])>> = vec![Vec::new(); kps.len()];
    let mut truth0 = None;
    let mut started = 0;
    for set in 0..sets {
        let truths: Vec<FlightTruth> = kps
            .iter()
            .enumerate()
            .map(|(ik, &kp)| world.truth(kp, seed0 + 1000 * ik as u64 + set as u64))
            .collect();
        let logs: Vec<FlightLog> = truths.iter().map(|t| world.log(t)).collect();
        let opts = HeightOptions {
            kp: kps.to_vec(),
            structure: HeightStructure::Loop,
            joint: true,
            ..Default::default()
        };
        let Ok(mut fits) = identify::fit_height(&logs, &opts) else {
            continue;
        };
        let fit = fits.remove(0);
        let Some(p) = fit.param("mass_kg") else {
            continue;
        };
        started += usize::from(fit.initial == identify::InitialCondition::Estimate);
        est.push((p.value, p.ci95, p.std_error));
        for ((flights, t), w) in per_kp.iter_mut().zip(&truths).zip(&fit.window) {
            flights.push((t.clone(), *w));
        }
        truth0.get_or_insert(truths[0].clone());
    }
    let truth = truth0?;
    let information: f64 = per_kp
        .iter()
        .map(|f| cramer_rao(f, world.heights_only).map_or(0.0, |c| c[0].powi(-2)))
        .sum();
    Some(CoverageRow {
        started,
        ..CoverageRow::of(
            kps[0],
            "mass_kg",
            truth.mass_kg,
            &est,
            information.powf(-0.5),
        )
    })
}

/// The experiment and measured speeds of a flight's window, as the fit selects them.
fn window_of(table: &Table, window: [f64; 2]) -> (Experiment, Vec<f64>) {
    let t = &table.columns[0];
    let idx: Vec<usize> = (0..t.len())
        .filter(|&k| t[k] >= window[0] && t[k] <= window[1])
        .collect();
    let h = &table.columns[2];
    let exp = Experiment {
        time: idx.iter().map(|&k| t[k]).collect(),
        input: idx.iter().map(|&k| table.columns[1][k]).collect(),
        output: idx.iter().map(|&k| h[k]).collect(),
        weight: idx
            .iter()
            .enumerate()
            .map(|(i, &k)| if i > 0 && h[k] == h[k - 1] { 0.0 } else { 1.0 })
            .collect(),
    };
    (exp, idx.iter().map(|&k| table.columns[4][k]).collect())
}

/// Standard deviations of m, kd and T at the bound (module docs), from the flights and the
/// windows their fits used.
fn cramer_rao(flights: &[(FlightTruth, [f64; 2])], heights_only: bool) -> Option<[f64; 3]> {
    const LAGS: usize = 60;
    // Pooled auto- and cross-covariances of the height and speed errors at the truth.
    let mut acc = vec![[0.0f64; 4]; LAGS + 1];
    let mut count = vec![0.0f64; LAGS + 1];
    let mut per_flight = Vec::new();
    for (truth, window) in flights {
        let held = flight_log(truth);
        let clean = flight_log(&FlightTruth {
            held_fraction: 0.0,
            ..truth.clone()
        });
        let (exp_all, v_all) = window_of(&clean, *window);
        let r0 = exp_all.input[0];
        let r: Vec<f64> = exp_all.input.iter().map(|v| v - r0).collect();
        let (hs, vs) = simulate_loop_states(
            &exp_all.time,
            &r,
            truth.mass_kg,
            truth.kd,
            truth.kp,
            truth.delay_s,
        );
        // The rest level is the hover height the flight rests at before the step.
        let h0 = exp_all.input[0];
        let eh: Vec<f64> = (0..hs.len())
            .map(|k| exp_all.output[k] - (hs[k] + h0))
            .collect();
        let ev: Vec<f64> = (0..vs.len()).map(|k| v_all[k] - vs[k]).collect();
        for lag in 0..=LAGS.min(eh.len().saturating_sub(1)) {
            for k in lag..eh.len() {
                acc[lag][0] += eh[k] * eh[k - lag];
                acc[lag][1] += eh[k] * ev[k - lag]; // h now, v before
                acc[lag][2] += ev[k] * eh[k - lag]; // v now, h before
                acc[lag][3] += ev[k] * ev[k - lag];
                count[lag] += 1.0;
            }
        }
        per_flight.push((truth.clone(), window_of(&held, *window)));
    }
    let gamma: Vec<[f64; 4]> = acc
        .iter()
        .zip(&count)
        .enumerate()
        // A Bartlett taper keeps the truncated covariance positive definite.
        .map(|(lag, (a, c))| a.map(|v| v / c.max(1.0) * (1.0 - lag as f64 / (LAGS + 1) as f64)))
        .collect();
    // The information of each flight, summed and averaged: the bound of one flight.
    let mut info = Mat::<f64>::zeros(4, 4);
    let mut n = 0.0f64;
    for (truth, (exp, v)) in &per_flight {
        let used: Vec<usize> = (0..exp.time.len())
            .filter(|&k| exp.weight[k] > 0.0)
            .collect();
        let p = LoopProblem::new(vec![(exp, truth.kp)], DelayOption::Estimate);
        let p = if heights_only {
            p
        } else {
            p.with_speeds(vec![Some(v.as_slice())], 1.0)
        };
        let theta = [truth.mass_kg, truth.kd, truth.delay_s, exp.input[0]];
        let mut r = vec![0.0; p.len()];
        p.eval(&theta, &mut r);
        let inf = f64::INFINITY;
        let j = jacobian(
            &p,
            &theta,
            &r,
            &[1e-3, 0.0, 0.0, -inf],
            &[1e3, 1e4, 1.0, inf],
        );
        // Rows: the used heights, then every speed (none for logs without it).
        let nh = used.len();
        let nv = if heights_only { 0 } else { v.len() };
        let idx = |row: usize| {
            if row < nh {
                (0usize, used[row])
            } else {
                (1usize, row - nh)
            }
        };
        let m = nh + nv;
        let sigma = Mat::<f64>::from_fn(m, m, |a, b| {
            let ((sa, ka), (sb, kb)) = (idx(a), idx(b));
            let (later, lag, first_is_later) = if ka >= kb {
                (sa, ka - kb, true)
            } else {
                (sb, kb - ka, false)
            };
            if lag > LAGS {
                return 0.0;
            }
            let earlier = if first_is_later { sb } else { sa };
            let g = gamma[lag];
            match (later, earlier) {
                (0, 0) => g[0],
                (0, 1) => g[1],
                (1, 0) => g[2],
                _ => g[3],
            }
        });
        let llt = sigma.llt(faer::Side::Lower).ok()?;
        let sj = llt.solve(&j);
        info = info + j.transpose() * &sj;
        n += 1.0;
    }
    let info = Mat::<f64>::from_fn(4, 4, |a, b| info[(a, b)] / n.max(1.0));
    let inv = info
        .llt(faer::Side::Lower)
        .ok()?
        .solve(Mat::<f64>::identity(4, 4));
    Some([inv[(0, 0)].sqrt(), inv[(1, 1)].sqrt(), inv[(2, 2)].sqrt()])
}
