//! Pitch identification (the report's section 4): G(s) = k(s + a)/(s² + 2ζωn s + ωn²), with
//! an optional dead time, from sinusoidal tests, from a table of amplitudes, or from time
//! responses.
//!
//! Frequency fits, on points (ωᵢ, Hᵢ) with Hᵢ = (meas/ref)·e^(jφᵢ):
//! - first estimate by bounded linear least squares (Clarabel). Magnitudes only:
//!   Mᵢ²|D(jωᵢ)|² = |N(jωᵢ)|² is linear in c1 = 4ζ²ωn² − 2ωn², c0 = ωn⁴, p1 = k², p0 = k²a²:
//!   minimise Σ (Mᵢ²ωᵢ⁴ + c1 Mᵢ²ωᵢ² + c0 Mᵢ² − p1 ωᵢ² − p0)² with c0, p1, p0 ≥ 0.
//!   With phase (Levy's method): N(jω) − H·D(jω) = 0 is linear in (k, k·a, 2ζωn, ωn²), with
//!   2ζωn, ωn² ≥ 0, on H·e^(jωT) over a grid of delays T.
//! - refinement by bounded Levenberg–Marquardt on |G(jωᵢ)| − Mᵢ (as the report's nlinfit on its
//!   eq 49) or on the real and imaginary parts of G(jωᵢ)e^(−jωᵢT) − Hᵢ.
//!
//! Magnitudes cannot tell a zero at −a from one at +a (eq 49 holds a²): a magnitude-only fit
//! reports a ≥ 0 and says the sign is ambiguous. With phase, the sign is fitted. A complex fit
//! that ignores a dead time pushes the zero into the right half-plane to imitate the delay's
//! phase lag, so with phase the delay is estimated by default.
//!
//! Sine points are read against the held reference (its fundamental lags the samples by ω·dt/2
//! and is scaled by sinc(ω·dt/2)). What remains is the aliasing of the held reference's
//! harmonics at 2π/dt ± ω back onto ω in the sampled response: a bias of about 1 % at
//! 10 rad/s and 3 % at 20 rad/s for dt = 0.03 s, small beside the report's reading errors; a
//! fit of the exact discrete-time (ZOH) frequency response would remove it.

use super::experiment::DataRef;
use super::lm::{self, LmReport, LmSettings, Residuals};
use super::sine::{estimate_frequency, fit_sine, moving_segments};
use super::tf_fit::{self, status_text, TfFit, TfOptions};
use super::{qp, DelayOption, IdentifyError, Param};
use crate::log::FlightLog;
use crate::model::pitch::PitchModel;
use crate::model::tf::{pairs, TransferFunction};
use faer::{c64, Mat};
use serde::{Deserialize, Serialize};

/// One point of a measured frequency response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FreqPoint {
    /// rad/s
    pub w: f64,
    pub ref_amp: f64,
    pub meas_amp: f64,
    /// rad, response relative to reference; absent for amplitude-only tables
    pub phase: Option<f64>,
}

impl FreqPoint {
    fn ratio(&self) -> f64 {
        self.meas_amp / self.ref_amp
    }
}

/// A measured frequency response (the report's Table 3, or the output of sine fitting).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrequencyTable {
    pub name: String,
    pub points: Vec<FreqPoint>,
}

impl FrequencyTable {
    /// Reads a CSV with columns `w`, `ref_amp`, `meas_amp` and optionally `phase`.
    pub fn from_csv(name: &str, bytes: &[u8]) -> Result<Self, IdentifyError> {
        let bad = |row: usize, column: &str, message: String| IdentifyError::Table {
            file: name.into(),
            row,
            column: column.into(),
            message,
        };
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(bytes);
        let header: Vec<String> = rdr
            .headers()
            .map_err(|e| bad(1, "-", e.to_string()))?
            .iter()
            .map(str::to_string)
            .collect();
        let col = |n: &str| header.iter().position(|h| h == n);
        let (Some(iw), Some(ir), Some(im)) = (col("w"), col("ref_amp"), col("meas_amp")) else {
            return Err(bad(
                1,
                "w, ref_amp, meas_amp",
                format!("missing column(s); the header has {header:?}"),
            ));
        };
        let ip = col("phase");
        let mut points = Vec::new();
        for (i, rec) in rdr.records().enumerate() {
            let row = i + 2;
            let rec = rec.map_err(|e| bad(row, "-", e.to_string()))?;
            let num = |j: usize, n: &str| -> Result<f64, IdentifyError> {
                let s = rec
                    .get(j)
                    .ok_or_else(|| bad(row, n, "missing value".into()))?;
                let v: f64 = s
                    .parse()
                    .map_err(|_| bad(row, n, format!("not a number: {s:?}")))?;
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(bad(row, n, format!("not finite: {s}")))
                }
            };
            let p = FreqPoint {
                w: num(iw, "w")?,
                ref_amp: num(ir, "ref_amp")?,
                meas_amp: num(im, "meas_amp")?,
                phase: ip.map(|j| num(j, "phase")).transpose()?,
            };
            for (v, n) in [(p.w, "w"), (p.ref_amp, "ref_amp"), (p.meas_amp, "meas_amp")] {
                if v <= 0.0 {
                    return Err(bad(row, n, format!("must be > 0, got {v}")));
                }
            }
            points.push(p);
        }
        let t = FrequencyTable {
            name: name.into(),
            points,
        };
        t.validate()?;
        Ok(t)
    }

    /// At least 3 points at distinct positive frequencies.
    pub fn validate(&self) -> Result<(), IdentifyError> {
        if self.points.len() < 3 {
            return Err(IdentifyError::TooFewSamples {
                file: self.name.clone(),
                found: self.points.len(),
                needed: 3,
            });
        }
        Ok(())
    }

    fn has_phase(&self) -> bool {
        self.points.iter().all(|p| p.phase.is_some())
    }
}

/// What to fit to the frequency points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FreqFitKind {
    /// Complex where every point has a phase, magnitude otherwise.
    #[default]
    Auto,
    Magnitude,
    Complex,
}

/// Options of `quadid fit pitch-table`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PitchTableOptions {
    pub fit: FreqFitKind,
    /// The sample time of the tests (s); points at or above its Nyquist limit π/dt are refused.
    pub sample_time: Option<f64>,
    /// `estimate` (default where there is phase), `none`, or seconds.
    pub delay: Option<DelayOption>,
    pub max_iterations: usize,
}

impl Default for PitchTableOptions {
    fn default() -> Self {
        Self {
            fit: FreqFitKind::Auto,
            sample_time: None,
            delay: None,
            max_iterations: LmSettings::default().max_iterations,
        }
    }
}

/// Options of `quadid fit pitch-sine`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PitchSineOptions {
    pub time: String,
    pub input: String,
    pub output: String,
    pub fit: FreqFitKind,
    pub delay: Option<DelayOption>,
    /// Seconds of each segment skipped as transient (default: 40 % of it, at least two
    /// periods and 1 s).
    pub settle: Option<f64>,
    pub max_iterations: usize,
}

impl Default for PitchSineOptions {
    fn default() -> Self {
        Self {
            time: "t".into(),
            input: "theta_ref".into(),
            output: "theta".into(),
            fit: FreqFitKind::Auto,
            delay: None,
            settle: None,
            max_iterations: LmSettings::default().max_iterations,
        }
    }
}

/// A pitch model fitted to a frequency response.
#[derive(Debug, Clone, Serialize)]
pub struct PitchFit {
    pub kind: &'static str,
    pub k: f64,
    pub a: f64,
    pub wn: f64,
    pub zeta: f64,
    pub delay_s: f64,
    pub num: Vec<f64>,
    pub den: Vec<f64>,
    pub poles: Vec<[f64; 2]>,
    pub zeros: Vec<[f64; 2]>,
    /// Sum of squared errors of the amplitude ratio meas/ref.
    pub sse: f64,
    /// Sum of squared errors of the fitted residuals (amplitude, or complex response).
    pub sse_fitted: f64,
    pub fit: FreqFitKind,
    /// How the sign of the zero was decided.
    pub zero_sign: &'static str,
    pub params: Vec<Param>,
    pub points: Vec<PointOut>,
    pub status: String,
    pub iterations: usize,
    pub method: String,
    pub data: Vec<DataRef>,
}

/// A measured point as reported: ω, the amplitude ratio, its dB, and the phase.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PointOut {
    pub w: f64,
    pub magnitude: f64,
    pub magnitude_db: f64,
    pub phase: Option<f64>,
}

impl PitchFit {
    pub fn model(&self) -> TransferFunction {
        PitchModel {
            k: self.k,
            a: self.a,
            wn: self.wn,
            zeta: self.zeta,
            delay: self.delay_s,
        }
        .transfer_function()
        .unwrap_or_else(|_| TransferFunction::gain(0.0).expect("static gain is valid"))
    }
    pub fn kind(&self) -> &'static str {
        self.kind
    }
}

/// The residuals of a frequency fit: θ = [k, a, ωn, ζ, T?].
struct FreqProblem<'a> {
    points: &'a [FreqPoint],
    complex: bool,
    delay: DelayOption,
}

impl FreqProblem<'_> {
    fn model(&self, th: &[f64]) -> PitchModel {
        let delay = match self.delay {
            DelayOption::Estimate => th[4],
            DelayOption::None => 0.0,
            DelayOption::Fixed(t) => t,
        };
        PitchModel {
            k: th[0],
            a: th[1],
            wn: th[2],
            zeta: th[3],
            delay,
        }
    }
}

impl Residuals for FreqProblem<'_> {
    fn len(&self) -> usize {
        self.points.len() * if self.complex { 2 } else { 1 }
    }
    fn eval(&self, th: &[f64], out: &mut [f64]) -> bool {
        let m = self.model(th);
        for (i, p) in self.points.iter().enumerate() {
            if self.complex {
                let Ok(g) = m.transfer_function() else {
                    return false;
                };
                let h = c64::from_polar(p.ratio(), p.phase.unwrap_or(0.0));
                let d = g.eval(c64::new(0.0, p.w)) - h;
                out[2 * i] = d.re;
                out[2 * i + 1] = d.im;
            } else {
                out[i] = m.magnitude(p.w) - p.ratio();
            }
        }
        out.iter().all(|v| v.is_finite())
    }
}

/// Fits eq 48 to a frequency response.
pub fn fit_pitch_table(
    table: &FrequencyTable,
    opts: &PitchTableOptions,
) -> Result<PitchFit, IdentifyError> {
    if let Some(dt) = opts.sample_time {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(IdentifyError::InvalidOption {
                name: "sample_time",
                message: format!("must be > 0 s, got {dt}"),
            });
        }
        let nyquist = std::f64::consts::PI / dt;
        if let Some(p) = table.points.iter().find(|p| p.w >= nyquist) {
            return Err(IdentifyError::AboveNyquist {
                file: table.name.clone(),
                omega: p.w,
                nyquist,
            });
        }
    }
    fit_points(table, opts.fit, opts.delay, opts.max_iterations, vec![])
}

fn fit_points(
    table: &FrequencyTable,
    fit: FreqFitKind,
    delay: Option<DelayOption>,
    max_iter: usize,
    data: Vec<DataRef>,
) -> Result<PitchFit, IdentifyError> {
    table.validate()?;
    let complex = match fit {
        FreqFitKind::Auto => table.has_phase(),
        FreqFitKind::Magnitude => false,
        FreqFitKind::Complex if table.has_phase() => true,
        FreqFitKind::Complex => {
            return Err(IdentifyError::InvalidOption {
                name: "fit",
                message: "a complex fit needs a phase at every point".into(),
            });
        }
    };
    let delay = delay.unwrap_or(if complex {
        DelayOption::Estimate
    } else {
        DelayOption::None
    });
    let problem = FreqProblem {
        points: &table.points,
        complex,
        delay,
    };
    let theta0 = if complex {
        levy_start(&table.points, delay)
    } else {
        magnitude_start(&table.points)
    };
    let inf = f64::INFINITY;
    let mut lower = vec![-inf, if complex { -inf } else { 0.0 }, 1e-6, 1e-4];
    let mut upper = vec![inf, inf, inf, 10.0];
    let mut theta0 = theta0;
    if delay == DelayOption::Estimate {
        lower.push(0.0);
        upper.push(1.0);
    } else {
        theta0.truncate(4);
    }
    let settings = LmSettings {
        max_iterations: max_iter,
        ..LmSettings::default()
    };
    let lm = lm::minimize(&problem, &theta0, &lower, &upper, &settings);
    Ok(report(table, &problem, &lm, fit, data))
}

fn report(
    table: &FrequencyTable,
    problem: &FreqProblem,
    lm: &LmReport,
    fit: FreqFitKind,
    data: Vec<DataRef>,
) -> PitchFit {
    let m = problem.model(&lm.theta);
    let g = m
        .transfer_function()
        .unwrap_or_else(|_| TransferFunction::gain(0.0).expect("valid"));
    let sse = table
        .points
        .iter()
        .map(|p| (m.magnitude(p.w) - p.ratio()).powi(2))
        .sum();
    let mut names = vec!["k", "a", "wn", "zeta"];
    if problem.delay == DelayOption::Estimate {
        names.push("delay_s");
    }
    let names: Vec<String> = names.into_iter().map(String::from).collect();
    PitchFit {
        kind: if data.is_empty() { "pitch-table" } else { "pitch-sine" },
        k: m.k,
        a: m.a,
        wn: m.wn,
        zeta: m.zeta,
        delay_s: m.delay,
        num: g.num().to_vec(),
        den: g.den().to_vec(),
        poles: pairs(&g.poles()),
        zeros: pairs(&g.zeros()),
        sse,
        sse_fitted: lm.sse,
        fit: if problem.complex { FreqFitKind::Complex } else { FreqFitKind::Magnitude },
        zero_sign: if problem.complex { "fitted from the phase" } else { "ambiguous: magnitudes cannot tell a zero at -a from one at +a; a >= 0 reported" },
        params: tf_fit::theta_params(&names, lm),
        points: table.points.iter().map(|p| PointOut { w: p.w, magnitude: p.ratio(), magnitude_db: 20.0 * p.ratio().log10(), phase: p.phase }).collect(),
        status: status_text(&lm.status),
        iterations: lm.iterations,
        method: format!(
            "{} fit of k(s+a)/(s^2+2 zeta wn s+wn^2), delay {}: bounded linear least squares start (Clarabel), bounded Levenberg-Marquardt; requested {:?}",
            if problem.complex { "complex" } else { "magnitude" },
            problem.delay,
            fit
        ),
        data,
    }
}

/// The magnitude-only linear start of the module docs: [k, a, ωn, ζ, T = 0].
fn magnitude_start(points: &[FreqPoint]) -> Vec<f64> {
    let a = Mat::from_fn(points.len(), 4, |i, j| {
        let (w2, m2) = (points[i].w.powi(2), points[i].ratio().powi(2));
        [-m2 * w2, -m2, w2, 1.0][j]
    });
    let b: Vec<f64> = points
        .iter()
        .map(|p| p.ratio().powi(2) * p.w.powi(4))
        .collect();
    let inf = f64::INFINITY;
    let x = qp::bounded_least_squares(&a, &b, &[-inf, 1e-9, 1e-9, 0.0], &[inf; 4], &[])
        .unwrap_or_else(|_| vec![0.0, 1.0, 1.0, 1.0]);
    let wn = x[1].max(1e-9).powf(0.25);
    let zeta = ((x[0] + 2.0 * wn * wn) / (4.0 * wn * wn))
        .max(1e-4)
        .sqrt()
        .min(5.0);
    let k = x[2].max(1e-12).sqrt();
    vec![k, (x[3] / (k * k)).sqrt(), wn, zeta, 0.0]
}

/// Levy's linear start on H·e^(jωT), the best over a grid of delays: [k, a, ωn, ζ, T].
fn levy_start(points: &[FreqPoint], delay: DelayOption) -> Vec<f64> {
    let grid: Vec<f64> = match delay {
        DelayOption::Estimate => (0..=40).map(|i| i as f64 * 0.005).collect(),
        DelayOption::None => vec![0.0],
        DelayOption::Fixed(t) => vec![t],
    };
    let mut best = (f64::INFINITY, vec![1.0, 1.0, 1.0, 0.5, 0.0]);
    for t in grid {
        let h: Vec<c64> = points
            .iter()
            .map(|p| c64::from_polar(p.ratio(), p.phase.unwrap_or(0.0) + p.w * t))
            .collect();
        // k·jω + k·a − H·jω·d1 − H·d0 = −H ω²   (unknowns k, ka, d1, d0)
        let rows = 2 * points.len();
        let a = Mat::from_fn(rows, 4, |r, j| {
            let (i, im) = (r / 2, r % 2 == 1);
            let (w, hi) = (points[i].w, h[i]);
            let v = [
                c64::new(0.0, w),
                c64::new(1.0, 0.0),
                -hi * c64::new(0.0, w),
                -hi,
            ][j];
            if im {
                v.im
            } else {
                v.re
            }
        });
        let b: Vec<f64> = (0..rows)
            .map(|r| {
                let v = -h[r / 2] * points[r / 2].w.powi(2);
                if r % 2 == 1 {
                    v.im
                } else {
                    v.re
                }
            })
            .collect();
        let inf = f64::INFINITY;
        let Ok(x) = qp::bounded_least_squares(&a, &b, &[-inf, -inf, 1e-9, 1e-9], &[inf; 4], &[])
        else {
            continue;
        };
        let wn = x[3].sqrt();
        let th = vec![
            x[0],
            if x[0] != 0.0 { x[1] / x[0] } else { 0.0 },
            wn,
            (x[2] / (2.0 * wn)).clamp(1e-4, 10.0),
            t,
        ];
        let problem = FreqProblem {
            points,
            complex: true,
            delay: DelayOption::Estimate,
        };
        let mut r = vec![0.0; problem.len()];
        if problem.eval(&th, &mut r) {
            let sse: f64 = r.iter().map(|v| v * v).sum();
            if sse < best.0 {
                best = (sse, th);
            }
        }
    }
    best.1
}

/// `quadid fit pitch-sine`: every sinusoid segment of every log gives one point; together they
/// make one frequency response and one model.
pub fn fit_pitch_sine(
    logs: &[FlightLog],
    opts: &PitchSineOptions,
) -> Result<PitchFit, IdentifyError> {
    let mut points = Vec::new();
    let mut data = Vec::new();
    for log in logs {
        let (p, d) = sine_points(log, opts)?;
        points.extend(p);
        data.extend(d);
    }
    points.sort_by(|a, b| a.w.total_cmp(&b.w));
    unwrap_phases(&mut points);
    let table = FrequencyTable {
        name: logs.iter().map(|l| l.name()).collect::<Vec<_>>().join(", "),
        points,
    };
    fit_points(&table, opts.fit, opts.delay, opts.max_iterations, data)
}

/// Phases continuous along ω, starting in (−π, π] at the lowest frequency.
fn unwrap_phases(points: &mut [FreqPoint]) {
    let wrapped: Vec<f64> = points.iter().map(|p| p.phase.unwrap_or(0.0)).collect();
    let un = crate::model::tf::unwrap(&wrapped);
    for (p, u) in points.iter_mut().zip(un) {
        p.phase = Some(u);
    }
}

fn sine_points(
    log: &FlightLog,
    opts: &PitchSineOptions,
) -> Result<(Vec<FreqPoint>, Vec<DataRef>), IdentifyError> {
    let (t, r, y) = (
        log.time(),
        log.column(&opts.input)?,
        log.column(&opts.output)?,
    );
    let dt = log.sample_time();
    let nyquist = std::f64::consts::PI / dt;
    let mut points = Vec::new();
    let mut data = Vec::new();
    for (s, e) in moving_segments(t, r, 1.0) {
        let (ts, rs) = (&t[s..e], &r[s..e]);
        let Some(w) = estimate_frequency(ts, rs) else {
            continue;
        };
        if w >= nyquist {
            return Err(IdentifyError::AboveNyquist {
                file: log.name().into(),
                omega: w,
                nyquist,
            });
        }
        let period = 2.0 * std::f64::consts::PI / w;
        // The transient of the loop (time constant ~1/(ζωn), unknown before the fit) must die
        // out before the steady-state sine is read: skip 40 % of the segment, at least two
        // periods and 1 s.
        let settle = opts.settle.unwrap_or(
            (2.0 * period)
                .max(1.0)
                .max(0.4 * (ts[ts.len() - 1] - ts[0])),
        );
        let k0 = s + ts.partition_point(|&x| x < ts[0] + settle);
        if t[e - 1] - t[k0.min(e - 1)] < 1.5 * period {
            continue;
        }
        let (Some(fr), Some(fy)) = (
            fit_sine(&t[k0..e], &r[k0..e], w),
            fit_sine(&t[k0..e], &y[k0..e], w),
        ) else {
            continue;
        };
        // The reference acts held between samples (the link and the drone hold it, as the
        // time-domain simulations do); the fundamental of a held sinusoid lags its samples by
        // ω·dt/2 and is scaled by sinc(ω·dt/2), so the point is taken against that signal.
        let half = 0.5 * w * dt;
        let held_amp = fr.amplitude * half.sin() / half;
        let lag = fy.phase - (fr.phase - half);
        let phase = (lag + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        points.push(FreqPoint {
            w,
            ref_amp: held_amp,
            meas_amp: fy.amplitude,
            phase: Some(phase),
        });
        data.push(DataRef {
            name: log.name().into(),
            input: opts.input.clone(),
            output: opts.output.clone(),
            window: [t[k0], t[e - 1]],
            samples: e - k0,
            held_samples: 0,
        });
    }
    if points.is_empty() {
        return Err(IdentifyError::NoExperiment {
            file: log.name().into(),
            message: format!("no sinusoid segment found in {}", opts.input),
        });
    }
    Ok((points, data))
}

/// Options of `quadid fit pitch-time`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PitchTimeOptions {
    pub time: String,
    pub input: String,
    pub output: String,
    pub window: Option<[f64; 2]>,
    pub delay: DelayOption,
    pub max_iterations: usize,
}

impl Default for PitchTimeOptions {
    fn default() -> Self {
        Self {
            time: "t".into(),
            input: "theta_ref".into(),
            output: "theta".into(),
            window: None,
            delay: DelayOption::Estimate,
            max_iterations: 100,
        }
    }
}

/// `quadid fit pitch-time`: 2 poles and 1 zero (and a dead time) from one or several time
/// responses. Several logs are "concatenated" as the report's section 4.4 does, but each as its
/// own experiment from its own rest, so no artificial jump enters the fit.
pub fn fit_pitch_time(logs: &[FlightLog], opts: &PitchTimeOptions) -> Result<TfFit, IdentifyError> {
    let tf_opts = TfOptions {
        input: opts.input.clone(),
        output: opts.output.clone(),
        time: opts.time.clone(),
        poles: 2,
        zeros: 1,
        delay: opts.delay,
        window: opts.window,
        reference: None,
        joint: true,
        max_iterations: opts.max_iterations,
    };
    let mut fits = tf_fit::fit_tf(logs, &tf_opts)?;
    let mut fit = fits.pop().ok_or_else(|| IdentifyError::InvalidOption {
        name: "logs",
        message: "no log given".into(),
    })?;
    fit.kind = "pitch-time";
    Ok(fit)
}
