//! The physical height loop with its delay inside: m·ḧ(t) = F(t − T),
//! F_k = kp·(r_k − h_k) − kd·ḣ_k computed at each sample time t_k and held until the next.
//! The richer `loop_lag` structure puts a first-order lag of the drone's own vertical-speed
//! loop between the command and the thrust: τ·Ḟa + Fa = F(t − T), m·ḧ = Fa.
//!
//! The plant is a double integrator under a piecewise-constant force (or its exponential
//! approach, with the lag), so it is integrated exactly between events: the sample times
//! (where the controller reads h, ḣ and computes F_k) and the switch times t_k + T (where F_k
//! reaches the vehicle). A fractional-sample delay is as exact as a whole-sample one. Heights
//! are deviations from the level the experiment rests at, which is a fitted offset h0.

use super::super::lm::Residuals;
use super::super::{DelayOption, Experiment};
use crate::model::pade;
use crate::model::{poly, ModelError, TransferFunction};

/// The loop's physics: mass (kg), the inner gain kd, the delay T (s) and the lag τ (s; 0 is
/// the report's loop).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopPhysics {
    pub mass: f64,
    pub kd: f64,
    pub delay: f64,
    pub lag: f64,
}

impl LoopPhysics {
    /// The report's loop (no lag).
    pub fn new(mass: f64, kd: f64, delay: f64) -> Self {
        Self {
            mass,
            kd,
            delay,
            lag: 0.0,
        }
    }

    /// Heights and vertical speeds at `time` under outer gain `kp`, for a reference `r`
    /// (deviations from rest).
    pub fn simulate(&self, time: &[f64], r: &[f64], kp: f64) -> (Vec<f64>, Vec<f64>) {
        simulate_states(time, r, *self, kp, None, [0.0; 2])
    }

    /// As [`simulate`](Self::simulate), with the loop not at rest at `time[0]`: its height
    /// `start[0]` off the level it rests at and its speed `start[1]`, the command in flight
    /// through the delay (and the lagged thrust) the one that state calls for under a reference
    /// at rest.
    pub fn simulate_from(
        &self,
        time: &[f64],
        r: &[f64],
        kp: f64,
        start: [f64; 2],
    ) -> (Vec<f64>, Vec<f64>) {
        simulate_states(time, r, *self, kp, None, start)
    }

    /// As [`simulate`](Self::simulate), with the controller acting on measurements: the height
    /// plus `height_noise[k]` and the speed plus `speed_noise[k]` at sample k, as on the drone
    /// (the noise inside the loop). Returns the true heights and speeds.
    pub fn simulate_with_noise(
        &self,
        time: &[f64],
        r: &[f64],
        kp: f64,
        height_noise: &[f64],
        speed_noise: &[f64],
    ) -> (Vec<f64>, Vec<f64>) {
        self.simulate_with_noise_from(time, r, kp, [0.0; 2], height_noise, speed_noise)
    }

    /// [`simulate_with_noise`](Self::simulate_with_noise) from `start`, as
    /// [`simulate_from`](Self::simulate_from) takes it.
    pub fn simulate_with_noise_from(
        &self,
        time: &[f64],
        r: &[f64],
        kp: f64,
        start: [f64; 2],
        height_noise: &[f64],
        speed_noise: &[f64],
    ) -> (Vec<f64>, Vec<f64>) {
        simulate_states(time, r, *self, kp, Some((height_noise, speed_noise)), start)
    }

    /// H/Href with e^(−sT) replaced by its [3/3] Padé approximant P = Pn/Pd:
    /// H/Href = kp·Pn / (m s² (τs + 1) Pd + Pn (kp + kd s)).
    pub fn closed_loop(&self, kp: f64) -> Result<TransferFunction, ModelError> {
        let (pn, pd) = pade(self.delay, 3)?;
        let num = poly::scale(&pn, kp);
        let plant = if self.lag > 0.0 {
            vec![self.mass * self.lag, self.mass, 0.0, 0.0]
        } else {
            vec![self.mass, 0.0, 0.0]
        };
        let den = poly::add(&poly::mul(&plant, &pd), &poly::mul(&pn, &[self.kd, kp]));
        TransferFunction::new(num, den)
    }
}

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
    simulate_states(time, r, LoopPhysics::new(m, kd, delay), kp, None, [0.0; 2])
}

/// The motion over `dt` under a thrust that starts at `fa` and approaches `fc` with time
/// constant `lag` (at once when `lag` is 0), in units of force/mass: (Δh − v·dt, Δv, thrust
/// at the end).
pub fn lagged_motion(fa: f64, fc: f64, lag: f64, dt: f64) -> (f64, f64, f64) {
    lagged(fa, fc, lag, dt)
}

/// [`lagged_motion`] in any [`Scalar`].
fn lagged<S: Scalar>(fa: S, fc: S, lag: S, dt: S) -> (S, S, S) {
    let half = S::constant(0.5);
    if lag.value() <= 0.0 {
        return (half * fc * dt * dt, fc * dt, fc);
    }
    let ratio = S::constant(0.0) - dt / lag;
    let decay = ratio.exp();
    let gap = fa - fc;
    // ∫Fa = fc·dt + gap·τ(1 − e), ∫∫Fa = fc·dt²/2 + gap·τ(dt − τ(1 − e)).
    let one_minus = S::constant(0.0) - ratio.exp_m1();
    (
        half * fc * dt * dt + gap * lag * (dt - lag * one_minus),
        fc * dt + gap * lag * one_minus,
        fc + gap * decay,
    )
}

/// The numbers the loop's simulation runs on: f64, or [`Dual`] to carry its derivatives.
pub(crate) trait Scalar:
    Copy
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
{
    fn constant(v: f64) -> Self;
    fn value(self) -> f64;
    fn exp(self) -> Self;
    fn exp_m1(self) -> Self;
}

impl Scalar for f64 {
    fn constant(v: f64) -> Self {
        v
    }
    fn value(self) -> f64 {
        self
    }
    fn exp(self) -> Self {
        f64::exp(self)
    }
    fn exp_m1(self) -> Self {
        f64::exp_m1(self)
    }
}

/// A value with its derivatives with respect to N variables (forward mode): the mass, kd and
/// the delay, and with a fitted start the height and speed the window starts at.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Dual<const N: usize> {
    pub v: f64,
    pub d: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// The `i`th of the N variables at `v`.
    fn variable(v: f64, i: usize) -> Self {
        let mut d = [0.0; N];
        d[i] = 1.0;
        Self { v, d }
    }
}

impl<const N: usize> std::ops::Add for Dual<N> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            v: self.v + o.v,
            d: std::array::from_fn(|i| self.d[i] + o.d[i]),
        }
    }
}

impl<const N: usize> std::ops::Sub for Dual<N> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self {
            v: self.v - o.v,
            d: std::array::from_fn(|i| self.d[i] - o.d[i]),
        }
    }
}

impl<const N: usize> std::ops::Mul for Dual<N> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Self {
            v: self.v * o.v,
            d: std::array::from_fn(|i| self.d[i] * o.v + self.v * o.d[i]),
        }
    }
}

impl<const N: usize> std::ops::Div for Dual<N> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        Self {
            v: q,
            d: std::array::from_fn(|i| (self.d[i] - q * o.d[i]) / o.v),
        }
    }
}

impl<const N: usize> Scalar for Dual<N> {
    fn constant(v: f64) -> Self {
        Self { v, d: [0.0; N] }
    }
    fn value(self) -> f64 {
        self.v
    }
    fn exp(self) -> Self {
        let e = self.v.exp();
        Self {
            v: e,
            d: self.d.map(|d| d * e),
        }
    }
    fn exp_m1(self) -> Self {
        let e = self.v.exp();
        Self {
            v: self.v.exp_m1(),
            d: self.d.map(|d| d * e),
        }
    }
}

fn simulate_states(
    time: &[f64],
    r: &[f64],
    p: LoopPhysics,
    kp: f64,
    noise: Option<(&[f64], &[f64])>,
    start: [f64; 2],
) -> (Vec<f64>, Vec<f64>) {
    run_loop(time, r, [p.mass, p.kd, p.delay, p.lag], kp, noise, start)
}

/// The event-driven simulation (module docs) in any [`Scalar`], for the physics
/// [mass, kd, delay, lag], from the height and speed `start` (deviations from rest). Until
/// the first sample's command reaches the vehicle, the one in effect (and the lagged thrust) is
/// what the start calls for under a reference at rest, −(kp·h + kd·v): the history the window
/// does not hold is taken as that (all 0 from rest).
fn run_loop<S: Scalar>(
    time: &[f64],
    r: &[f64],
    [mass, kd, delay, lag]: [S; 4],
    kp: f64,
    noise: Option<(&[f64], &[f64])>,
    [h_start, v_start]: [S; 2],
) -> (Vec<S>, Vec<S>) {
    let n = time.len();
    let zero = S::constant(0.0);
    let mut out = Vec::with_capacity(n);
    let mut speeds = Vec::with_capacity(n);
    let (mut h, mut v, mut tc) = (h_start, v_start, S::constant(time[0]));
    let mut force = vec![zero; n];
    let kp = S::constant(kp);
    // The commanded force (per unit mass) in effect, and the thrust following it.
    let mut command = zero - (kp * h + kd * v) / mass;
    let mut thrust = command;
    let (mut k, mut j) = (0, 0);
    while k < n || j < k {
        // Next event: a sample (k) or a switch (j); at a tie the sample comes first so that
        // with T = 0 the command computed at t_k acts from t_k on.
        let ts = if k < n { time[k] } else { f64::INFINITY };
        let tw = if j < k {
            time[j] + delay.value()
        } else {
            f64::INFINITY
        };
        if ts.min(tw).is_infinite() {
            break;
        }
        // The event's time: a switch moves with the delay, a sample does not.
        let te = if ts <= tw {
            S::constant(ts)
        } else {
            S::constant(time[j]) + delay
        };
        let dt = te - tc;
        let (dh, dv, next) = lagged(thrust, command, lag, dt);
        h = h + v * dt + dh;
        v = v + dv;
        thrust = next;
        tc = te;
        if ts <= tw {
            out.push(h);
            speeds.push(v);
            let (nh, nv) = noise.map_or((0.0, 0.0), |(a, b)| (a[k], b[k]));
            force[k] =
                kp * (S::constant(r[k]) - (h + S::constant(nh))) - kd * (v + S::constant(nv));
            k += 1;
        } else {
            command = force[j] / mass;
            j += 1;
        }
    }
    (out, speeds)
}

/// The loop's response to its controller's reading errors alone: δh, δv, the change that
/// errors nh and nv of the height and speed the controller reads at each sample make to the
/// true heights and speeds (what [`LoopPhysics::simulate_with_noise`] adds to the noise-free
/// response, which is linear in them). Its events (samples and switches, in [`run_loop`]'s
/// order) are laid out once with each one's motion, for the many draws of noise a fitted loop
/// is flown with, and for the transpose ([`Self::adjoint`]).
pub struct NoiseResponse {
    kp: f64,
    kd: f64,
    mass: f64,
    /// Ok(k) sample k, Err(j) the switch to command j; the motion over the interval before it.
    events: Vec<(Result<usize, usize>, Motion)>,
    samples: usize,
}

/// The motion over dt of [`lagged`], linear in the thrust and the command: h += dt·v +
/// ah·thrust + bh·command, v += av·thrust + bv·command, thrust = at·thrust + (1 − at)·command.
#[derive(Clone, Copy)]
struct Motion {
    dt: f64,
    ah: f64,
    bh: f64,
    av: f64,
    bv: f64,
    at: f64,
}

impl Motion {
    fn over(dt: f64, lag: f64) -> Self {
        let (ah, av, at) = if lag <= 0.0 {
            (0.0, 0.0, 0.0)
        } else {
            let one_minus = -(-dt / lag).exp_m1();
            (
                lag * (dt - lag * one_minus),
                lag * one_minus,
                1.0 - one_minus,
            )
        };
        Self {
            dt,
            ah,
            bh: 0.5 * dt * dt - ah,
            av,
            bv: dt - av,
            at,
        }
    }
}

impl NoiseResponse {
    /// The loop `physics` under outer gain `kp` on the samples `time`.
    pub fn new(physics: &LoopPhysics, time: &[f64], kp: f64) -> Self {
        let n = time.len();
        // The same comparisons and sums as run_loop, so the same order and steps.
        let mut events = Vec::with_capacity(2 * n);
        let (mut k, mut j, mut tc) = (0, 0, time.first().copied().unwrap_or(0.0));
        while k < n || j < k {
            let ts = if k < n { time[k] } else { f64::INFINITY };
            let tw = if j < k {
                time[j] + physics.delay
            } else {
                f64::INFINITY
            };
            if ts.min(tw).is_infinite() {
                break;
            }
            let (event, te) = if ts <= tw {
                k += 1;
                (Ok(k - 1), ts)
            } else {
                j += 1;
                (Err(j - 1), time[j - 1] + physics.delay)
            };
            events.push((event, Motion::over(te - tc, physics.lag)));
            tc = te;
        }
        Self {
            kp,
            kd: physics.kd,
            mass: physics.mass,
            events,
            samples: n,
        }
    }

    /// (δh, δv) on the samples for the reading errors `nh` and `nv`.
    pub fn respond(&self, nh: &[f64], nv: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let [one] = self.respond_lanes([nh], [nv]);
        one
    }

    /// [`Self::respond`] for `L` pairs of reading errors at once. One response is a
    /// recursion bound by the latency of its own sums; `L` of them side by side, each lane
    /// the same operations in the same order (so the same numbers as one at a time), fill
    /// the core's pipelines and vector lanes.
    pub fn respond_lanes<const L: usize>(
        &self,
        nh: [&[f64]; L],
        nv: [&[f64]; L],
    ) -> [(Vec<f64>, Vec<f64>); L] {
        let n = self.samples;
        assert!(
            nh.iter().chain(&nv).all(|x| x.len() >= n),
            "a reading error shorter than the {n} samples"
        );
        let mut dh = vec![[0.0; L]; n];
        let mut dv = vec![[0.0; L]; n];
        let mut force = vec![[0.0; L]; n];
        let (mut h, mut v, mut thrust, mut command) = ([0.0; L], [0.0; L], [0.0; L], [0.0; L]);
        for &(event, m) in &self.events {
            for l in 0..L {
                h[l] += m.dt * v[l] + m.ah * thrust[l] + m.bh * command[l];
                v[l] += m.av * thrust[l] + m.bv * command[l];
                thrust[l] = m.at * thrust[l] + (1.0 - m.at) * command[l];
            }
            match event {
                Ok(k) => {
                    dh[k] = h;
                    dv[k] = v;
                    for l in 0..L {
                        force[k][l] = -self.kp * (h[l] + nh[l][k]) - self.kd * (v[l] + nv[l][k]);
                    }
                }
                Err(j) => {
                    for l in 0..L {
                        command[l] = force[j][l] / self.mass;
                    }
                }
            }
        }
        std::array::from_fn(|l| {
            (
                dh.iter().map(|x| x[l]).collect(),
                dv.iter().map(|x| x[l]).collect(),
            )
        })
    }

    /// The transpose of [`Self::respond`]: the gradients (∂J/∂nh, ∂J/∂nv) of
    /// J = Σₖ ch[k]·δh[k] + cv[k]·δv[k], by one backward pass over the events, what a forward
    /// response per noise sample would give.
    pub fn adjoint(&self, ch: &[f64], cv: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let n = self.samples;
        // Adjoints of the state after each event (height, speed, thrust, command) and of
        // each sample's command.
        let (mut hb, mut vb, mut tb, mut cb) = (0.0, 0.0, 0.0, 0.0);
        let mut fb = vec![0.0; n];
        let (mut gh, mut gv) = (vec![0.0; n], vec![0.0; n]);
        for &(event, m) in self.events.iter().rev() {
            match event {
                Ok(k) => {
                    // F_k = −kp·(h + nh_k) − kd·(v + nv_k), then the sample's outputs.
                    gh[k] = -self.kp * fb[k];
                    gv[k] = -self.kd * fb[k];
                    hb += gh[k] + ch[k];
                    vb += gv[k] + cv[k];
                }
                Err(j) => {
                    // command = F_j / m.
                    fb[j] += cb / self.mass;
                    cb = 0.0;
                }
            }
            let thrust = m.ah * hb + m.av * vb + m.at * tb;
            cb += m.bh * hb + m.bv * vb + (1.0 - m.at) * tb;
            vb += m.dt * hb;
            tb = thrust;
        }
        (gh, gv)
    }
}

/// H/Href of the loop with e^(−sT) replaced by its [3/3] Padé approximant P = Pn/Pd:
/// H/Href = kp·Pn / (m s² Pd + Pn (kp + kd s)).
pub fn padé_closed_loop(
    m: f64,
    kd: f64,
    kp: f64,
    delay: f64,
) -> Result<TransferFunction, ModelError> {
    LoopPhysics::new(m, kd, delay).closed_loop(kp)
}

/// Which physical parameters a joint fit of several flights shares. The mass always is (one
/// drone); kd and the delay are each shared or fitted per flight. Written `m`, `m,kd`,
/// `m,delay` or `m,kd,delay`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Share {
    pub kd: bool,
    pub delay: bool,
}

impl Share {
    /// Mass, kd and delay all shared.
    pub const ALL: Share = Share {
        kd: true,
        delay: true,
    };
}

impl std::fmt::Display for Share {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("m")?;
        if self.kd {
            f.write_str(",kd")?;
        }
        if self.delay {
            f.write_str(",delay")?;
        }
        Ok(())
    }
}

impl std::str::FromStr for Share {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let (kd, delay) = match text {
            "m" => (false, false),
            "m,kd" => (true, false),
            "m,delay" => (false, true),
            "m,kd,delay" => (true, true),
            other => {
                return Err(format!(
                    "share: expected m, m,kd, m,delay or m,kd,delay (the mass is always shared), got {other:?}"
                ))
            }
        };
        Ok(Share { kd, delay })
    }
}

impl serde::Serialize for Share {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for Share {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

/// The output-error problem of the loop over one or more experiments (each with its kp):
/// θ = [m, kd (one, or one per flight), T (if estimated: one, or one per flight), τ (the
/// lagged loop), h0 per experiment, and with a fitted start x0[e] = [height off h0, speed] at
/// each experiment's first sample].
pub struct LoopProblem<'a> {
    exps: Vec<(&'a Experiment, f64)>,
    delay: DelayOption,
    share: Share,
    lag: bool,
    /// Per experiment: its state at its first sample fitted (else the loop rests there).
    starts: Vec<bool>,
    /// Measured vertical speeds per experiment (on its samples) and the weight of their
    /// residuals beside the heights'; a weight of 0 fits the heights alone.
    speeds: Vec<Option<&'a [f64]>>,
    speed_weight: f64,
}

impl<'a> LoopProblem<'a> {
    /// The report's loop, every physical parameter shared.
    pub fn new(exps: Vec<(&'a Experiment, f64)>, delay: DelayOption) -> Self {
        let speeds = vec![None; exps.len()];
        let starts = vec![false; exps.len()];
        Self {
            exps,
            delay,
            share: Share::ALL,
            lag: false,
            starts,
            speeds,
            speed_weight: 0.0,
        }
    }

    /// The same problem sharing only what `share` names across the experiments.
    pub fn sharing(mut self, share: Share) -> Self {
        self.share = share;
        self
    }

    /// The same problem with the lag τ of the drone's speed loop estimated (shared).
    pub fn with_lag(mut self, lag: bool) -> Self {
        self.lag = lag;
        self
    }

    /// The same problem with the height and speed at the first sample fitted, rather than
    /// taken at rest, for the experiments `starts` names (one flag an experiment).
    pub fn with_starts(mut self, starts: Vec<bool>) -> Self {
        assert_eq!(starts.len(), self.exps.len(), "one flag an experiment");
        self.starts = starts;
        self
    }

    /// Per experiment, whether the state at its first sample is fitted.
    pub fn starts(&self) -> &[bool] {
        &self.starts
    }

    fn any_start(&self) -> bool {
        self.starts.iter().any(|s| *s)
    }

    /// The same problem with measured speeds fitted beside the heights, weighted by `weight`
    /// (σ_h/σ_v, so both kinds of residual count by their noise).
    pub fn with_speeds(mut self, speeds: Vec<Option<&'a [f64]>>, weight: f64) -> Self {
        self.speeds = speeds;
        self.speed_weight = weight;
        self
    }

    /// A problem like this one (sharing, lag, start) over the same experiments, without
    /// speeds.
    pub fn like(&self) -> Self {
        Self::new(self.exps.clone(), self.delay)
            .sharing(self.share)
            .with_lag(self.lag)
            .with_starts(self.starts.clone())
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

    /// kd per flight (only with several flights and kd not shared).
    fn kd_per_flight(&self) -> bool {
        !self.share.kd && self.exps.len() > 1
    }

    fn delay_per_flight(&self) -> bool {
        !self.share.delay && self.exps.len() > 1
    }

    fn kds(&self) -> usize {
        if self.kd_per_flight() {
            self.exps.len()
        } else {
            1
        }
    }

    fn delays(&self) -> usize {
        match (self.estimates_delay(), self.delay_per_flight()) {
            (false, _) => 0,
            (true, false) => 1,
            (true, true) => self.exps.len(),
        }
    }

    fn lag_index(&self) -> usize {
        1 + self.kds() + self.delays()
    }

    fn offset_index(&self) -> usize {
        self.lag_index() + usize::from(self.lag)
    }

    /// Experiment `e`'s rest level in θ: the height its response is simulated about.
    pub(super) fn offset(&self, th: &[f64], e: usize) -> f64 {
        th[self.offset_index() + e]
    }

    /// θ's entry of experiment `e`'s height at its first sample (its speed is the next one).
    fn start_index(&self, e: usize) -> Option<usize> {
        let before = self.starts[..e].iter().filter(|s| **s).count();
        self.starts[e].then(|| self.offset_index() + self.exps.len() + 2 * before)
    }

    /// How many of θ's entries are starts.
    fn start_count(&self) -> usize {
        2 * self.starts.iter().filter(|s| **s).count()
    }

    /// Experiment `e`'s height (off its rest level) and speed at its first sample.
    pub fn start(&self, th: &[f64], e: usize) -> [f64; 2] {
        self.start_index(e).map_or([0.0; 2], |i| [th[i], th[i + 1]])
    }

    /// θ's entries for experiment `e`'s kd and delay (none when the delay is not estimated).
    fn kd_and_delay_index(&self, e: usize) -> (usize, Option<usize>) {
        let kd = 1 + if self.kd_per_flight() { e } else { 0 };
        let delay = self
            .estimates_delay()
            .then(|| 1 + self.kds() + if self.delay_per_flight() { e } else { 0 });
        (kd, delay)
    }

    /// The physics of experiment `e` from θ.
    pub fn physics(&self, th: &[f64], e: usize) -> LoopPhysics {
        let (kd_at, delay_at) = self.kd_and_delay_index(e);
        let kd = th[kd_at];
        let delay = match (self.delay, delay_at) {
            (_, Some(i)) => th[i],
            (DelayOption::Fixed(t), None) => t,
            _ => 0.0,
        };
        let lag = if self.lag { th[self.lag_index()] } else { 0.0 };
        LoopPhysics {
            mass: th[0],
            kd,
            delay,
            lag,
        }
    }

    pub fn names(&self) -> Vec<String> {
        let per = |name: &str, count: usize| -> Vec<String> {
            if count == 1 {
                vec![name.to_string()]
            } else {
                (0..count).map(|e| format!("{name}[{e}]")).collect()
            }
        };
        let mut n = vec!["mass_kg".to_string()];
        n.extend(per("kd", self.kds()));
        if self.delays() > 0 {
            n.extend(per("delay_s", self.delays()));
        }
        if self.lag {
            n.push("lag_s".into());
        }
        n.extend((0..self.exps.len()).map(|e| format!("h0[{e}]")));
        for e in (0..self.exps.len()).filter(|e| self.starts[*e]) {
            n.extend([format!("x0[{e}][0]"), format!("x0[{e}][1]")]);
        }
        n
    }

    /// Box bounds: a physical mass and gain, a delay up to 1 s, a lag up to 2 s.
    pub fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let mut lo = vec![1e-3];
        let mut hi = vec![1e3];
        lo.extend(vec![0.0; self.kds()]);
        hi.extend(vec![1e4; self.kds()]);
        lo.extend(vec![0.0; self.delays()]);
        hi.extend(vec![1.0; self.delays()]);
        if self.lag {
            lo.push(0.0);
            hi.push(2.0);
        }
        let free = self.exps.len() + self.start_count();
        lo.extend(vec![f64::NEG_INFINITY; free]);
        hi.extend(vec![f64::INFINITY; free]);
        (lo, hi)
    }

    /// θ0 from a delay-free estimate of m and kd, the delay (and lag) from a grid search.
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
        let build = |t: f64, lag: f64| {
            let mut th = vec![mass];
            th.extend(vec![kd; self.kds()]);
            th.extend(vec![t; self.delays()]);
            if self.lag {
                th.push(lag);
            }
            th.extend(offsets.iter().copied());
            th.extend(vec![0.0; self.start_count()]);
            th
        };
        let delays: Vec<f64> = if self.estimates_delay() {
            (0..=20).map(|i| i as f64 * 0.025).collect()
        } else {
            vec![0.0]
        };
        let lags: &[f64] = if self.lag {
            &[0.0, 0.05, 0.1, 0.2, 0.4]
        } else {
            &[0.0]
        };
        if delays.len() * lags.len() == 1 {
            return build(0.0, 0.0);
        }
        let mut r = vec![0.0; self.len()];
        let mut best = (f64::INFINITY, build(0.0, 0.0));
        for &lag in lags {
            for &t in &delays {
                let th = build(t, lag);
                if self.eval(&th, &mut r) {
                    let sse: f64 = r.iter().map(|v| v * v).sum();
                    if sse < best.0 {
                        best = (sse, th);
                    }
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
    pub(super) fn simulate_states(&self, th: &[f64]) -> Vec<(Vec<f64>, Vec<f64>)> {
        self.exps
            .iter()
            .enumerate()
            .map(|(e, (exp, kp))| {
                let r0 = exp.input[0];
                let r: Vec<f64> = exp.input.iter().map(|v| v - r0).collect();
                let h0 = self.offset(th, e);
                let (h, v) =
                    self.physics(th, e)
                        .simulate_from(&exp.time, &r, *kp, self.start(th, e));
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

    /// Forward mode through the event-driven simulation: every height and speed carries its
    /// derivatives with respect to the mass, kd and the delay, and with a fitted start to the
    /// start's height and speed ([`Dual`]); a switch time moves with the delay, a sample time
    /// does not. The lagged loop is left to central differences (its lag's bound at 0 is where
    /// the motion's formula changes).
    fn eval_jacobian(&self, th: &[f64], out: &mut [f64], jac: &mut faer::Mat<f64>) -> Option<bool> {
        if self.lag {
            return None;
        }
        Some(if self.any_start() {
            self.forward_jacobian::<5>(th, out, jac)
        } else {
            self.forward_jacobian::<3>(th, out, jac)
        })
    }
}

impl LoopProblem<'_> {
    /// [`Residuals::eval_jacobian`] with N = 3 variables per experiment (mass, kd, delay), or
    /// 5 with the start's height and speed.
    fn forward_jacobian<const N: usize>(
        &self,
        th: &[f64],
        out: &mut [f64],
        jac: &mut faer::Mat<f64>,
    ) -> bool {
        jac.fill(0.0);
        let mut sims = Vec::with_capacity(self.exps.len());
        for (e, (exp, kp)) in self.exps.iter().enumerate() {
            let p = self.physics(th, e);
            let r0 = exp.input[0];
            let r: Vec<f64> = exp.input.iter().map(|v| v - r0).collect();
            let vars = [
                Dual::<N>::variable(p.mass, 0),
                Dual::variable(p.kd, 1),
                Dual::variable(p.delay, 2),
                Dual::constant(0.0),
            ];
            let start = match self.start(th, e) {
                [h, v] if N == 5 && self.starts[e] => [Dual::variable(h, 3), Dual::variable(v, 4)],
                [h, v] => [Dual::constant(h), Dual::constant(v)],
            };
            sims.push(run_loop(&exp.time, &r, vars, *kp, None, start));
        }
        // θ's column of each of the N variables in experiment e (none for a delay that is
        // not estimated).
        let columns = |e: usize| -> [Option<usize>; N] {
            let (kd, delay) = self.kd_and_delay_index(e);
            let start = self.start_index(e);
            std::array::from_fn(|i| match i {
                0 => Some(0),
                1 => Some(kd),
                2 => delay,
                _ => start.map(|s| s + i - 3),
            })
        };
        let mut row = 0;
        for (e, ((exp, _), (h, _))) in self.exps.iter().zip(&sims).enumerate() {
            let h0 = th[self.offset_index() + e];
            for k in 0..exp.time.len() {
                let w = exp.weight[k];
                if w > 0.0 {
                    out[row] = w * (h[k].v + h0 - exp.output[k]);
                    for (i, col) in columns(e).into_iter().enumerate() {
                        if let Some(c) = col {
                            jac[(row, c)] = w * h[k].d[i];
                        }
                    }
                    jac[(row, self.offset_index() + e)] = w;
                    row += 1;
                }
            }
        }
        if self.speed_weight > 0.0 {
            let w = self.speed_weight;
            for (e, ((_, v), meas)) in sims.iter().zip(&self.speeds).enumerate() {
                for (sim, m) in v.iter().zip(meas.iter().flat_map(|m| m.iter())) {
                    out[row] = w * (sim.v - m);
                    for (i, col) in columns(e).into_iter().enumerate() {
                        if let Some(c) = col {
                            jac[(row, c)] = w * sim.d[i];
                        }
                    }
                    row += 1;
                }
            }
        }
        out.iter().all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::lm;
    use crate::simulate::{step_response, time_grid};

    #[test]
    fn the_noise_response_is_the_simulation_s_and_its_adjoint_its_transpose() {
        // (Four responses side by side are each checked against the one alone, exactly.)
        // ⟨(ch, cv), (δh, δv)⟩ = ⟨(gh, gv), (nh, nv)⟩ for random weights and reading errors,
        // δ the forward simulation with the errors less the one without: on a jittered grid
        // with a delay off it, on a whole-sample delay (switches tying with samples), with no
        // delay, and with the lagged loop. To rounding: 1e-9 of the terms' absolute sum.
        let mut rng = crate::synth::Rng::new(77);
        let mut time = vec![0.0];
        for _ in 1..400 {
            let last = *time.last().expect("a sample");
            time.push(last + 0.05 + 0.03 * rng.uniform());
        }
        let uniform = time_grid(20.0, 0.05);
        let cases = [
            (&time, LoopPhysics::new(0.42, 0.8, 0.1)),
            (&uniform, LoopPhysics::new(0.42, 0.8, 0.1)),
            (&uniform, LoopPhysics::new(0.5, 1.2, 0.0)),
            (
                &time,
                LoopPhysics {
                    lag: 0.15,
                    ..LoopPhysics::new(0.42, 0.8, 0.13)
                },
            ),
        ];
        for (time, physics) in cases {
            let n = time.len();
            let r: Vec<f64> = time
                .iter()
                .map(|t| if *t > 2.0 { 0.5 } else { 0.0 })
                .collect();
            let kp = 1.5;
            let clean = physics.simulate_from(time, &r, kp, [0.01, -0.02]);
            for _ in 0..5 {
                let draw = |rng: &mut crate::synth::Rng| -> Vec<f64> {
                    (0..n).map(|_| rng.normal()).collect()
                };
                let (nh, nv, ch, cv) = (
                    draw(&mut rng),
                    draw(&mut rng),
                    draw(&mut rng),
                    draw(&mut rng),
                );
                let (h, v) =
                    physics.simulate_with_noise_from(time, &r, kp, [0.01, -0.02], &nh, &nv);
                let response = NoiseResponse::new(&physics, time, kp);
                let (gh, gv) = response.adjoint(&ch, &cv);
                // The response alone against the whole simulation less the noise-free one:
                // to rounding of the heights (1e-12 m) and speeds.
                let (dh, dv) = response.respond(&nh, &nv);
                for k in 0..n {
                    assert!(
                        (dh[k] - (h[k] - clean.0[k])).abs() < 1e-12
                            && (dv[k] - (v[k] - clean.1[k])).abs() < 1e-12,
                        "{physics:?}, sample {k}"
                    );
                }
                // Four responses side by side are each the one alone, to the bit.
                let lanes = response.respond_lanes([&nh, &ch, &nv, &cv], [&nv, &cv, &nh, &ch]);
                for (l, (a, b)) in [(&nh, &nv), (&ch, &cv), (&nv, &nh), (&cv, &ch)]
                    .into_iter()
                    .enumerate()
                {
                    assert_eq!(lanes[l], response.respond(a, b), "{physics:?}, lane {l}");
                }
                let (mut left, mut right, mut scale) = (0.0, 0.0, 0.0);
                for k in 0..n {
                    let terms = [ch[k] * (h[k] - clean.0[k]), cv[k] * (v[k] - clean.1[k])];
                    let back = [gh[k] * nh[k], gv[k] * nv[k]];
                    left += terms[0] + terms[1];
                    right += back[0] + back[1];
                    scale += terms.iter().chain(&back).map(|t| t.abs()).sum::<f64>();
                }
                assert!(
                    (left - right).abs() < 1e-9 * scale,
                    "{physics:?}: {left} against {right}"
                );
            }
        }
    }

    #[test]
    fn the_forward_mode_jacobian_matches_central_differences() {
        // Two steps at kp 1 and 2 on a 65 ms grid with held samples (weight 0), a delay off
        // the grid, speeds fitted beside the heights; shared and per-flight kd and delay.
        let exps: Vec<Experiment> = (0..2)
            .map(|i| {
                let time = time_grid(12.0, 0.065);
                let input: Vec<f64> = time
                    .iter()
                    .map(|&t| 1.0 + if t > 1.0 { 0.5 + 0.2 * i as f64 } else { 0.0 })
                    .collect();
                let output = time.iter().map(|t| 1.0 + 0.04 * t).collect();
                let weight = (0..time.len())
                    .map(|k| f64::from(u8::from(k % 6 != 1)))
                    .collect();
                Experiment {
                    time,
                    input,
                    output,
                    weight,
                }
            })
            .collect();
        let speeds: Vec<Vec<f64>> = exps
            .iter()
            .map(|e| e.time.iter().map(|t| 0.02 * t.sin()).collect())
            .collect();
        let m = || "m".parse::<Share>().expect("valid");
        for (share, delay, starts) in [
            (Share::ALL, DelayOption::Estimate, [false, false]),
            (m(), DelayOption::Estimate, [false, false]),
            (Share::ALL, DelayOption::Fixed(0.1), [false, false]),
            (Share::ALL, DelayOption::None, [false, false]),
            (Share::ALL, DelayOption::Estimate, [true, true]),
            (m(), DelayOption::Estimate, [true, true]),
            (m(), DelayOption::Estimate, [false, true]),
        ] {
            let problem = LoopProblem::new(vec![(&exps[0], 1.0), (&exps[1], 2.0)], delay)
                .sharing(share)
                .with_starts(starts.to_vec())
                .with_speeds(speeds.iter().map(|v| Some(v.as_slice())).collect(), 0.3);
            let (lo, _) = problem.bounds();
            let th: Vec<f64> = (0..lo.len())
                .map(|i| match i {
                    0 => 0.42,
                    _ if i < 1 + problem.kds() => 1.3 + 0.1 * i as f64,
                    _ if i < problem.offset_index() => 0.113 + 0.01 * i as f64,
                    _ => 0.01 * i as f64,
                })
                .collect();
            let direct = |th: &[f64], out: &mut [f64]| problem.eval(th, out);
            let label = format!("{share} {delay:?} starts {starts:?}");
            lm::assert_jacobian_matches_differences(&problem, &direct, &th, 1e-12, &label);
        }
    }

    #[test]
    fn from_a_start_off_rest_the_loop_returns_to_rest_as_its_free_response() {
        // Without a delay and with fast sampling the loop is m h'' = -kp h - kd h' (report eq.
        // 41 with the reference at rest), whose free response from (h0, v0) is closed form:
        // h = e^(-zeta wn t) (h0 cos wd t + (v0 + zeta wn h0)/wd sin wd t). The held command
        // costs O(dt) (as in the test below), so 1 ms gives 1e-3 of the start.
        let (m, kd, kp): (f64, f64, f64) = (0.42, 0.9, 1.2);
        let (wn, zeta) = ((kp / m).sqrt(), kd / (2.0 * (kp * m).sqrt()));
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let time = time_grid(8.0, 0.001);
        let r = vec![0.0; time.len()];
        let (h0, v0) = (0.05, -0.08);
        let (h, _) = LoopPhysics::new(m, kd, 0.0).simulate_from(&time, &r, kp, [h0, v0]);
        for (t, h) in time.iter().zip(&h) {
            let exact = (-zeta * wn * t).exp()
                * (h0 * (wd * t).cos() + (v0 + zeta * wn * h0) / wd * (wd * t).sin());
            assert!(
                (h - exact).abs() < 1e-3 * h0.abs().max(v0.abs()),
                "t {t}: {h} vs {exact}"
            );
        }
        // A delay holds the start's command through it: the motion under it is the start's
        // own constant force, -(kp h0 + kd v0)/m.
        let (h, v) = LoopPhysics::new(m, kd, 0.2).simulate_from(&time, &r, kp, [h0, v0]);
        let a = -(kp * h0 + kd * v0) / m;
        let k = 150; // 0.15 s, inside the delay
        let t = time[k];
        assert!((h[k] - (h0 + v0 * t + 0.5 * a * t * t)).abs() < 1e-12);
        assert!((v[k] - (v0 + a * t)).abs() < 1e-12);
    }

    #[test]
    fn noise_flown_from_a_start_adds_its_response_from_rest_to_the_start_s() {
        // The loop is linear, so a flight from a start under a step and noise is the noiseless
        // flight from that start plus the noise's response from rest: the fed-back bootstrap's
        // draws (bootstrap.rs) rest on that, flown from the fitted start as their clean
        // response is. The simulations are the same sums in another order: 1e-12.
        let physics = LoopPhysics::new(0.42, 0.9, 0.1);
        let time = time_grid(6.0, 0.03);
        let n = time.len();
        let r: Vec<f64> = time
            .iter()
            .map(|t| if *t >= 1.0 { 0.5 } else { 0.0 })
            .collect();
        let nh: Vec<f64> = (0..n)
            .map(|k| 0.005 * ((k * 7919) % 13) as f64 - 0.03)
            .collect();
        let nv: Vec<f64> = (0..n)
            .map(|k| 0.02 * ((k * 104_729) % 11) as f64 - 0.1)
            .collect();
        let start = [0.04, -0.07];
        let (h, v) = physics.simulate_with_noise_from(&time, &r, 1.2, start, &nh, &nv);
        let (hs, vs) = physics.simulate_from(&time, &r, 1.2, start);
        let (hn, vn) = physics.simulate_with_noise(&time, &vec![0.0; n], 1.2, &nh, &nv);
        for k in 0..n {
            assert!((h[k] - hs[k] - hn[k]).abs() < 1e-12, "height at {k}");
            assert!((v[k] - vs[k] - vn[k]).abs() < 1e-12, "speed at {k}");
        }
        // And the start matters: from rest the same flight differs by the start's response.
        let (h0, _) = physics.simulate_with_noise(&time, &r, 1.2, &nh, &nv);
        assert!((h[0] - h0[0] - start[0]).abs() < 1e-12);
    }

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
    fn with_a_lag_and_fast_sampling_the_loop_is_its_three_pole_transfer_function() {
        // m s² (τs + 1) H = kp (Href − H) − kd s H: the exact inter-sample integration under
        // the held command matches the continuous loop to O(dt), as without the lag.
        let p = LoopPhysics {
            mass: 0.42,
            kd: 1.3,
            delay: 0.0,
            lag: 0.15,
        };
        let kp = 2.0;
        let t = time_grid(10.0, 1e-3);
        let (h, _) = p.simulate(&t, &vec![1.0; t.len()], kp);
        let g = p.closed_loop(kp).expect("valid");
        assert_eq!(g.order(), 3);
        let y = step_response(&g, &t).expect("sim").output;
        let worst = h
            .iter()
            .zip(&y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 2e-3, "{worst}");
    }

    #[test]
    fn the_lagged_motion_is_the_integral_of_the_thrust_it_describes() {
        // Thrust fa → fc with time constant τ over dt, against a fine midpoint quadrature.
        let (fa, fc, lag, dt) = (0.7, -1.9, 0.15, 0.065);
        let (dh, dv, end) = lagged_motion(fa, fc, lag, dt);
        let steps = 100_000;
        let (mut v, mut h) = (0.0, 0.0);
        let step = dt / steps as f64;
        for i in 0..steps {
            let t = (i as f64 + 0.5) * step;
            let a = fc + (fa - fc) * (-t / lag).exp();
            h += v * step + 0.5 * a * step * step;
            v += a * step;
        }
        assert!((dv - v).abs() < 1e-9, "{dv} vs {v}");
        assert!((dh - h).abs() < 1e-9, "{dh} vs {h}");
        assert!((end - (fc + (fa - fc) * (-dt / lag).exp())).abs() < 1e-15);
        // Without a lag the thrust is the command at once.
        assert_eq!(
            lagged_motion(fa, fc, 0.0, dt),
            (0.5 * fc * dt * dt, fc * dt, fc)
        );
    }

    #[test]
    fn share_is_written_as_it_is_read() {
        for text in ["m", "m,kd", "m,delay", "m,kd,delay"] {
            let share: Share = text.parse().expect("valid");
            assert_eq!(share.to_string(), text);
        }
        assert_eq!(Share::ALL.to_string(), "m,kd,delay");
        for bad in ["kd", "", "m,m", "kd,m", "m,lag"] {
            assert!(bad.parse::<Share>().is_err(), "{bad}");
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
