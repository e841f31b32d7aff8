//! Synthetic flight logs with known ground truth, made by quadid's own simulators, for the
//! sample data in data/ and the tests. Deterministic: a seeded generator, no clock.
//!
//! - Height: the nonlinear quadrotor model (section 2.4, RK4) under the height loop
//!   m·ḧ = e^(−sT)·(sat(kp·(h_ref − h)) − kd·ḣ), the vertical-speed reference kp·(h_ref − h)
//!   saturated at ±vz_max, the controller run at the sample time, the thrust T = m g + F reaching
//!   the vehicle T seconds late; the altimeter adds Gaussian noise and repeats (holds) a
//!   fraction of its samples, as the real kit's does.
//! - Pitch: G(s) = k(s + a)/(s² + 2ζωn s + ωn²)·e^(−sT) (eq 48 with a dead time) driven by the
//!   sinusoids of the report's Table 3, and by the pulse of eq 50, with noise; and the
//!   sinusoid tests as the lab records them, one file per frequency ([`pitch_sine_files`]).

use crate::identify::height::loop_sim::lagged_motion;
use crate::model::pitch::PitchModel;
use crate::model::quadrotor::{self, QuadrotorParams};
use crate::simulate::forced_response;
use serde::Serialize;

/// splitmix64 with Box–Muller normals: small, seeded and the same on every machine.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    /// 64 random bits.
    pub fn bits(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    pub fn uniform(&mut self) -> f64 {
        (self.bits() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// `len` values ±`scale`, each sign a fair coin: white noise of variance scale², 64 draws
    /// per call of the generator.
    pub fn signs(&mut self, len: usize, scale: f64) -> Vec<f64> {
        let mut out = Vec::with_capacity(len);
        while out.len() < len {
            let b = self.bits();
            let take = (len - out.len()).min(64);
            out.extend((0..take).map(|i| if b >> i & 1 == 1 { scale } else { -scale }));
        }
        out
    }
    pub fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// A χ² draw with `dof` degrees of freedom (any positive real): twice a Gamma(dof/2, 1)
    /// draw by Marsaglia and Tsang's method (ACM TOMS 26, 2000), a shape under 1 raised to it
    /// by Gamma(a) = Gamma(a + 1)·U^(1/a).
    pub fn chi_square(&mut self, dof: f64) -> f64 {
        let a = 0.5 * dof;
        let (shape, boost) = if a < 1.0 {
            (a + 1.0, self.uniform().max(1e-300).powf(1.0 / a))
        } else {
            (a, 1.0)
        };
        let d = shape - 1.0 / 3.0;
        let c = 1.0 / (9.0 * d).sqrt();
        loop {
            let x = self.normal();
            let v = (1.0 + c * x).powi(3);
            if v <= 0.0 {
                continue;
            }
            let u = self.uniform().max(1e-300);
            if u < 1.0 - 0.0331 * x.powi(4) || u.ln() < 0.5 * x * x + d * (1.0 - v + v.ln()) {
                return 2.0 * d * v * boost;
            }
        }
    }
}

/// The ground truth of a height log.
#[derive(Debug, Clone, Serialize)]
pub struct HeightTruth {
    pub mass_kg: f64,
    pub kd: f64,
    pub kp: f64,
    pub delay_s: f64,
    pub vz_max: f64,
    pub dt: f64,
    pub step_time_s: f64,
    pub step_m: f64,
    pub noise_std_m: f64,
    /// Noise of the measured vertical speed (the `vz` column), m/s.
    pub speed_noise_std_m_s: f64,
    pub held_fraction: f64,
    pub seed: u64,
    pub saturates: bool,
}

/// A log as columns: names and values, the first column the time.
pub struct Table {
    pub names: Vec<&'static str>,
    pub columns: Vec<Vec<f64>>,
}

impl Table {
    /// A [`flight_log`]'s table with only t, h_ref and h kept, as the kit's logs are: the
    /// command and the measured speed left out.
    pub fn heights_only(mut self) -> Self {
        self.names.truncate(3);
        self.columns.truncate(3);
        self
    }

    pub fn to_csv(&self) -> String {
        let mut s = self.names.join(",");
        s.push('\n');
        for k in 0..self.columns[0].len() {
            let row: Vec<String> = self
                .columns
                .iter()
                .map(|c| format!("{:.6}", c[k]))
                .collect();
            s.push_str(&row.join(","));
            s.push('\n');
        }
        s
    }
}

/// A height-step flight: hover at 1 m from t = 0, a step of `step_m` at `step_time_s`, 20 s
/// after it. Columns t, h_ref, h (measured), vz_ref (sent), vz (measured vertical speed).
pub fn height_log(truth: &HeightTruth) -> Table {
    let params = QuadrotorParams {
        mass: truth.mass_kg,
        ..QuadrotorParams::default()
    };
    let (mut x, _) = quadrotor::hover(&params, [0.0, 0.0, -1.0], 0.0);
    let mut rng = Rng::new(truth.seed);
    let n = ((truth.step_time_s + 20.0) / truth.dt).round() as usize;
    let mut cols: Vec<Vec<f64>> = vec![Vec::with_capacity(n); 5];
    let mut forces = vec![0.0; n];
    let mut last_meas = 1.0;
    for k in 0..n {
        let t = k as f64 * truth.dt;
        let href = if t >= truth.step_time_s {
            1.0 + truth.step_m
        } else {
            1.0
        };
        let (h, vz) = (
            quadrotor::height(&quadrotor::inertial_state(&x)),
            -quadrotor::inertial_state(&x)[5],
        );
        let vz_ref = (truth.kp * (href - h)).clamp(-truth.vz_max, truth.vz_max);
        forces[k] = vz_ref - truth.kd * vz;
        if k == 0 || rng.uniform() >= truth.held_fraction {
            last_meas = h + truth.noise_std_m * rng.normal();
        }
        let vz_meas = vz + truth.speed_noise_std_m_s * rng.normal();
        for (c, v) in cols.iter_mut().zip([t, href, last_meas, vz_ref, vz_meas]) {
            c.push(v);
        }
        x = advance(&params, x, &forces, k, truth.dt, truth.delay_s);
    }
    Table {
        names: vec!["t", "h_ref", "h", "vz_ref", "vz"],
        columns: cols,
    }
}

/// Integrates from t_k to t_{k+1} with the force that reaches the vehicle in each part of the
/// interval (the command of sample j acts on [t_j + T, t_{j+1} + T)).
fn advance(
    params: &QuadrotorParams,
    x: [f64; 12],
    forces: &[f64],
    k: usize,
    dt: f64,
    delay: f64,
) -> [f64; 12] {
    let shift = delay / dt;
    let whole = shift.floor() as usize;
    let frac = shift - whole as f64;
    let force_at = |j: isize| if j >= 0 { forces[j as usize] } else { 0.0 };
    // In [t_k, t_k + frac·dt) the command of sample k − whole − 1 acts, then that of k − whole.
    let parts = [
        (frac * dt, force_at(k as isize - whole as isize - 1)),
        ((1.0 - frac) * dt, force_at(k as isize - whole as isize)),
    ];
    let mut x = x;
    for (h, f) in parts {
        if h <= 1e-12 {
            continue;
        }
        let u = [params.mass * params.gravity + f, 0.0, 0.0, 0.0];
        if let Ok(tr) = quadrotor::simulate(params, &x, |_| u, h, h / 4.0) {
            if let Some(last) = tr.states.last() {
                x = *last;
            }
        }
    }
    x
}

/// The ground truth of the pitch logs.
#[derive(Debug, Clone, Serialize)]
pub struct PitchTruth {
    pub model: PitchModel,
    pub dt: f64,
    pub noise_std_rad: f64,
    pub seed: u64,
    /// (ω rad/s, reference amplitude rad) of each sinusoid segment, as in Table 3.
    pub sines: Vec<(f64, f64)>,
}

/// Sinusoid segments in sequence, each at least 8 periods and 8 s, 3 s of rest between them.
/// Columns t, theta_ref, theta.
pub fn pitch_sine_log(truth: &PitchTruth) -> Table {
    let mut t_ref: Vec<(f64, f64, f64, f64)> = Vec::new(); // (start, end, w, amp)
    let mut t0 = 2.0;
    for &(w, amp) in &truth.sines {
        let periods = (8.0_f64).max((8.0 * w / (2.0 * std::f64::consts::PI)).ceil());
        let len = periods * 2.0 * std::f64::consts::PI / w;
        t_ref.push((t0, t0 + len, w, amp));
        t0 += len + 3.0;
    }
    let n = ((t0 + 1.0) / truth.dt).round() as usize;
    let time: Vec<f64> = (0..n).map(|k| k as f64 * truth.dt).collect();
    let r: Vec<f64> = time
        .iter()
        .map(|&t| {
            t_ref
                .iter()
                .find(|s| t >= s.0 && t < s.1)
                .map_or(0.0, |s| s.3 * (s.2 * (t - s.0)).sin())
        })
        .collect();
    pitch_table(truth, time, r)
}

/// The pulse of eq 50 (0.2 rad from 20 s to 23 s), 35 s in all.
pub fn pitch_pulse_log(truth: &PitchTruth) -> Table {
    let n = (35.0 / truth.dt).round() as usize;
    let time: Vec<f64> = (0..n).map(|k| k as f64 * truth.dt).collect();
    let r = time
        .iter()
        .map(|&t| if (20.0..23.0).contains(&t) { 0.2 } else { 0.0 })
        .collect();
    pitch_table(
        &PitchTruth {
            seed: truth.seed + 1,
            ..truth.clone()
        },
        time,
        r,
    )
}

fn pitch_table(truth: &PitchTruth, time: Vec<f64>, r: Vec<f64>) -> Table {
    let g = truth
        .model
        .transfer_function()
        .expect("ground-truth pitch model is valid");
    let y = forced_response(&g, &time, &r, None)
        .expect("the time grid is uniform and finite")
        .output;
    let mut rng = Rng::new(truth.seed);
    let y: Vec<f64> = y
        .into_iter()
        .map(|v| v + truth.noise_std_rad * rng.normal())
        .collect();
    Table {
        names: vec!["t", "theta_ref", "theta"],
        columns: vec![time, r, y],
    }
}

/// The height flight of data/height_kp1.0.csv: a 0.42 kg drone, kd 1.3, kp 1, a 0.1 s delay,
/// a 0.5 m step at 5 s, 65 ms sampling.
pub fn sample_height_truth() -> HeightTruth {
    HeightTruth {
        mass_kg: 0.42,
        kd: 1.3,
        kp: 1.0,
        delay_s: 0.1,
        vz_max: 1.0,
        dt: 0.065,
        step_time_s: 5.0,
        step_m: 0.5,
        noise_std_m: 0.005,
        speed_noise_std_m_s: 0.02,
        held_fraction: 0.15,
        seed: 1,
        saturates: false,
    }
}

/// The sample data of data/: (file name, CSV text, ground truth JSON).
pub fn sample_data() -> Vec<(String, String, String)> {
    let mut out = Vec::new();
    let base = sample_height_truth();
    let heights = [
        ("height_kp1.0", HeightTruth { ..base.clone() }),
        (
            "height_kp2.4",
            HeightTruth {
                kp: 2.4,
                step_m: 0.25,
                seed: 2,
                ..base.clone()
            },
        ),
        (
            "height_kp2.0_saturating",
            HeightTruth {
                kp: 2.0,
                step_m: 1.0,
                seed: 3,
                saturates: true,
                ..base.clone()
            },
        ),
    ];
    for (name, truth) in heights {
        out.push((
            format!("{name}.csv"),
            height_log(&truth).to_csv(),
            json(&truth),
        ));
    }
    let pitch = report_pitch_truth();
    out.push((
        "pitch_sines.csv".into(),
        pitch_sine_log(&pitch).to_csv(),
        json(&pitch),
    ));
    out.push((
        "pitch_pulse.csv".into(),
        pitch_pulse_log(&pitch).to_csv(),
        json(&pitch),
    ));
    out
}

/// The report's pitch model with a 60 ms dead time, at Table 3's frequencies and amplitudes.
pub fn report_pitch_truth() -> PitchTruth {
    PitchTruth {
        model: PitchModel {
            delay: 0.06,
            ..PitchModel::REPORT
        },
        dt: 0.03,
        noise_std_rad: 0.002,
        seed: 7,
        sines: vec![
            (1.0, 0.2),
            (2.0, 0.2),
            (3.0, 0.3),
            (5.0, 0.5),
            (10.0, 0.5),
            (15.0, 0.5),
            (20.0, 0.5),
        ],
    }
}

/// The ground truth of pitch sinusoid tests recorded one file per frequency.
#[derive(Debug, Clone, Serialize)]
pub struct PitchFilesTruth {
    pub model: PitchModel,
    pub dt: f64,
    /// The length of each file, s.
    pub duration_s: f64,
    pub noise_std_rad: f64,
    pub seed: u64,
    /// (ω rad/s, reference amplitude rad), one file each.
    pub sines: Vec<(f64, f64)>,
    /// How long the sinusoid had run, from rest, when the file starts: 0 for a file that
    /// starts at rest with the sinusoid at t = 0; more for one that starts mid-sinusoid with
    /// the loop still in its transient.
    pub lead_s: f64,
}

/// The report's pitch model with a 0.1 s delay outside the attitude loop, 20 s files at
/// 30 ms sampling with 5 mrad noise, at Table 3's frequencies and amplitudes (0.2–0.5 rad).
pub fn pitch_files_truth() -> PitchFilesTruth {
    PitchFilesTruth {
        model: PitchModel {
            delay: 0.1,
            ..PitchModel::REPORT
        },
        dt: 0.03,
        duration_s: 20.0,
        noise_std_rad: 0.005,
        seed: 11,
        sines: report_pitch_truth().sines,
        lead_s: 0.0,
    }
}

/// One log per sinusoid, named `pitch_w<ω>.csv`, each with columns t (from 0), theta_ref and
/// theta: A·sin(ω(t + lead)) held between samples through the delayed loop, simulated from
/// rest `lead_s` before the file starts, with its own noise (seeded by `seed` and the file's
/// place in `sines`).
pub fn pitch_sine_files(truth: &PitchFilesTruth) -> Vec<(String, Table)> {
    let g = truth
        .model
        .transfer_function()
        .expect("ground-truth pitch model is valid");
    let lead = (truth.lead_s / truth.dt).round() as usize;
    let n = (truth.duration_s / truth.dt).round() as usize;
    let sim_t: Vec<f64> = (0..lead + n).map(|k| k as f64 * truth.dt).collect();
    let mut out = Vec::new();
    for (i, &(w, amp)) in truth.sines.iter().enumerate() {
        let r: Vec<f64> = sim_t.iter().map(|&t| amp * (w * t).sin()).collect();
        let y = forced_response(&g, &sim_t, &r, None)
            .expect("the time grid is uniform and finite")
            .output;
        let mut rng = Rng::new(truth.seed.wrapping_mul(1000).wrapping_add(i as u64));
        let theta = y[lead..]
            .iter()
            .map(|v| v + truth.noise_std_rad * rng.normal())
            .collect();
        let time = (0..n).map(|k| k as f64 * truth.dt).collect();
        let table = Table {
            names: vec!["t", "theta_ref", "theta"],
            columns: vec![time, r[lead..].to_vec(), theta],
        };
        out.push((format!("pitch_w{w}.csv"), table));
    }
    out
}

fn json(v: &impl Serialize) -> String {
    serde_json::to_string_pretty(v).unwrap_or_default() + "\n"
}

/// A whole height flight as the lab flies it, with the noise inside the loop: on the ground,
/// take-off, hover, one or more reference steps, landing with the reference back to 0 and the
/// motors cut near the ground.
///
/// The vertical dynamics are integrated exactly (m·ḧ = F under a piecewise-constant force, a
/// ground that holds the drone up). The controller runs at the sample time on the *measured*
/// height and vertical speed (altimeter and speed-sensor noise, so the noise circulates in the
/// loop and the output error is coloured); the log then repeats (holds) a fraction of the
/// height samples, as the kit's logger does. Its speed reference
/// kp·(h_ref − h_meas) saturated at ±vz_max, and its force reaches the vehicle `delay_s` later.
/// A gust force (an Ornstein–Uhlenbeck process) can act on the vehicle as well.
#[derive(Debug, Clone, Serialize)]
pub struct FlightTruth {
    pub mass_kg: f64,
    pub kd: f64,
    pub kp: f64,
    pub delay_s: f64,
    /// A first-order lag (s) of the drone's own vertical-speed loop between the command and
    /// the thrust (0: the report's loop).
    pub lag_s: f64,
    pub vz_max: f64,
    pub dt: f64,
    /// The reference schedule (time s, level m), starting on the ground at 0; a level of 0
    /// after a flight is a landing.
    pub schedule: Vec<(f64, f64)>,
    /// Below this height during a landing the motors are cut.
    pub cut_height_m: f64,
    pub duration_s: f64,
    /// Height at which the recording starts (0: on the ground).
    pub start_height_m: f64,
    pub noise_std_m: f64,
    pub speed_noise_std_m_s: f64,
    pub held_fraction: f64,
    /// Standard deviation (N) and correlation time (s) of the gust force.
    pub gust_std_n: f64,
    pub gust_tau_s: f64,
    pub seed: u64,
}

impl FlightTruth {
    /// The lab's flight: on the ground, take-off to 1 m at 2 s, a step of `step_m` at 20 s,
    /// landing at 20 s + `hold_s`, 8 s more on the ground.
    pub fn lab(kp: f64, step_m: f64, seed: u64) -> Self {
        let hold = 20.0;
        Self {
            mass_kg: 0.42,
            kd: 1.3,
            kp,
            delay_s: 0.1,
            lag_s: 0.0,
            vz_max: 1.0,
            dt: 0.065,
            schedule: vec![(2.0, 1.0), (20.0, 1.0 + step_m), (20.0 + hold, 0.0)],
            cut_height_m: 0.15,
            duration_s: 20.0 + hold + 8.0,
            start_height_m: 0.0,
            noise_std_m: 0.005,
            speed_noise_std_m_s: 0.02,
            held_fraction: 0.15,
            gust_std_n: 0.0,
            gust_tau_s: 1.0,
            seed,
        }
    }

    /// The reference at time t.
    pub fn reference(&self, t: f64) -> f64 {
        self.schedule
            .iter()
            .take_while(|(ts, _)| *ts <= t)
            .last()
            .map_or(
                if self.start_height_m > 0.0 {
                    self.start_height_m
                } else {
                    0.0
                },
                |s| s.1,
            )
    }
}

/// A log of [`flight_log`] whose `vz` or `vz_ref` is not what the drone's loop acted on, as a
/// logger can get them wrong: what the plant structure's premise check must catch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogFault {
    /// `vz` is a second reading of the speed, with 0.05 m/s noise of its own.
    SecondSpeedReading,
    /// `vz` is the speed after a first-order filter of 0.2 s.
    FilteredSpeed,
    /// `vz_ref` is logged one sample late.
    LateCommand,
}

impl LogFault {
    pub const ALL: [LogFault; 3] = [
        LogFault::SecondSpeedReading,
        LogFault::FilteredSpeed,
        LogFault::LateCommand,
    ];

    /// Applies the fault to `table` (a [`flight_log`] sampled every `dt`), its noise drawn
    /// from `seed`.
    pub fn apply(self, table: &mut Table, dt: f64, seed: u64) {
        let column = |name: &str| {
            table
                .names
                .iter()
                .position(|n| *n == name)
                .expect("a flight log's column")
        };
        let (vz, cmd) = (column("vz"), column("vz_ref"));
        match self {
            LogFault::SecondSpeedReading => {
                let mut rng = Rng::new(seed);
                for v in &mut table.columns[vz] {
                    *v += 0.05 * rng.normal();
                }
            }
            LogFault::FilteredSpeed => {
                let a = (-dt / 0.2).exp();
                let mut y = table.columns[vz][0];
                for v in &mut table.columns[vz] {
                    y = a * y + (1.0 - a) * *v;
                    *v = y;
                }
            }
            LogFault::LateCommand => {
                let c = &mut table.columns[cmd];
                for k in (1..c.len()).rev() {
                    c[k] = c[k - 1];
                }
            }
        }
    }
}

/// A whole flight (see [`FlightTruth`]). Columns t, h_ref, h (measured), vz_ref (sent), vz
/// (measured vertical speed).
pub fn flight_log(truth: &FlightTruth) -> Table {
    let mut rng = Rng::new(truth.seed);
    let n = (truth.duration_s / truth.dt).round() as usize;
    let mut cols: Vec<Vec<f64>> = vec![Vec::with_capacity(n); 5];
    // Forces computed at each sample; the one of sample j acts on [t_j + T, t_{j+1} + T).
    let mut forces = vec![0.0; n];
    let mut cut = vec![false; n];
    let (mut h, mut v) = (truth.start_height_m, 0.0);
    let mut last_meas = h;
    let mut gust = 0.0;
    // The thrust (per unit mass, beside the gust) as it follows the command through the lag.
    let mut thrust = 0.0;
    let mut landing = false;
    let shift = truth.delay_s / truth.dt;
    let whole = shift.floor() as usize;
    let frac = shift - whole as f64;
    for k in 0..n {
        let t = k as f64 * truth.dt;
        let href = truth.reference(t);
        // On the ground the altimeter is below its range and reads 0.
        let noise = truth.noise_std_m * rng.normal();
        let h_meas = if h <= 0.0 { 0.0 } else { h + noise };
        if k == 0 || rng.uniform() >= truth.held_fraction {
            last_meas = h_meas;
        }
        let vz_meas = v + truth.speed_noise_std_m_s * rng.normal();
        // A reference of 0 after the flight is the landing: the loop descends until the cut.
        if href == 0.0 && t > truth.schedule.first().map_or(0.0, |s| s.0) {
            landing = true;
        }
        let motors_off = (landing && h < truth.cut_height_m) || (href == 0.0 && h <= 0.0);
        let vz_ref = (truth.kp * (href - h_meas)).clamp(-truth.vz_max, truth.vz_max);
        forces[k] = vz_ref - truth.kd * vz_meas;
        cut[k] = motors_off;
        for (c, val) in cols.iter_mut().zip([t, href, last_meas, vz_ref, vz_meas]) {
            c.push(val);
        }
        // The gust: exact OU update over dt.
        let phi = (-truth.dt / truth.gust_tau_s).exp();
        gust = phi * gust + truth.gust_std_n * (1.0 - phi * phi).sqrt() * rng.normal();
        let force_at = |j: isize| -> Option<f64> {
            (j >= 0)
                .then(|| forces[j as usize])
                .filter(|_| j < 0 || !cut[j as usize])
        };
        let g = 9.81;
        let parts = [
            (frac * truth.dt, k as isize - whole as isize - 1),
            ((1.0 - frac) * truth.dt, k as isize - whole as isize),
        ];
        for (span, j) in parts {
            if span <= 1e-12 {
                continue;
            }
            // With the motors cut the drone falls; before any command it rests (hover trim).
            let (command, extra) = match (j >= 0 && cut[j as usize], force_at(j)) {
                (true, _) => (0.0, -g),
                (false, Some(f)) => (f / truth.mass_kg, gust / truth.mass_kg),
                (false, None) => (0.0, if h > 0.0 { gust / truth.mass_kg } else { 0.0 }),
            };
            // The thrust approaches the command through the speed loop's lag; the gust and
            // gravity act directly. Without a lag the acceleration is one constant (computed
            // as it always was, so the sample logs stay bit for bit what they were).
            let (h1, v1) = if truth.lag_s > 0.0 {
                let (dh, dv, next) = lagged_motion(thrust, command, truth.lag_s, span);
                thrust = next;
                (
                    h + v * span + dh + 0.5 * extra * span * span,
                    v + dv + extra * span,
                )
            } else {
                let accel = match force_at(j) {
                    Some(f) if !(j >= 0 && cut[j as usize]) => (f + gust) / truth.mass_kg,
                    _ => extra,
                };
                (h + v * span + 0.5 * accel * span * span, v + accel * span)
            };
            if h1 <= 0.0 {
                (h, v) = (0.0, 0.0); // the ground
            } else {
                (h, v) = (h1, v1);
            }
        }
    }
    Table {
        names: vec!["t", "h_ref", "h", "vz_ref", "vz"],
        columns: cols,
    }
}
