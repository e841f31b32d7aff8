//! Intervals of the closed-loop fit from a parametric bootstrap (`bootstrap: N`, opt-in).
//!
//! With the noise inside the loop (the controller acts on the measured height and speed) the
//! loop's output errors are the loop's response to that noise, which no finite AR noise model
//! whitens, and the prediction-error intervals are too narrow (README: coverage 71–94 %). The
//! bootstrap flies the fitted loop again, N times, on the window's own time grid and reference,
//! with white measurement noise fed back through the controller as on the drone, holds the
//! logged samples the log held, refits each flight with the same options, and takes the spread
//! of the refitted parameters. Each physical parameter's standard error becomes the larger of
//! the fit's own and that spread. The noise levels come from the fit's residuals: σ of the
//! altimeter from the first differences of the height residuals (where the loop's response to
//! its noise is slow, a difference is the noise's own), the speed's likewise; both by the
//! median absolute deviation, so a few outliers do not set them. Its world is that noise alone:
//! residuals driven by slower disturbances (gusts, the drone's own dynamics, as on the real kit
//! flights) read a small σ, and the intervals stay as they were (README).

use super::*;
use crate::synth::Rng;

/// σ of white noise from the first differences of `e` over pairs whose both samples count
/// (weight > 0): median |Δe| / (0.6745·√2).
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
    Some(median / (0.6745 * std::f64::consts::SQRT_2))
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
    let sigma_v = p.speed.as_ref().and_then(|v| {
        let e: Vec<f64> = v.iter().zip(&model_speed).map(|(a, b)| a - b).collect();
        difference_sigma(&e, &vec![1.0; e.len()])
    });
    let h0 = sim[0];
    let names: Vec<String> = fit
        .params
        .iter()
        .filter(|q| !q.is_nuisance())
        .map(|q| q.name.clone())
        .collect();
    let one = HeightOptions {
        bootstrap: 0,
        structure: HeightStructure::Loop,
        ..opts.clone()
    };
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
        let flown = Prepared {
            exp: Experiment {
                output,
                ..exp.clone()
            },
            data: p.data.clone(),
            kp: p.kp,
            saturation: p.saturation.clone(),
            speed: p
                .speed
                .as_ref()
                .map(|_| (0..n).map(|k| v[k] + nv[k]).collect()),
            command: None,
        };
        let Ok(refit) = fit_structure(
            std::slice::from_ref(&flown),
            HeightStructure::Loop,
            &one,
            settings,
        ) else {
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
                let t = (q.ci95[1] - q.value) / q.std_error;
                *q = Param::new(name, q.value, sd, if t.is_finite() { t } else { 1.96 });
                fit.ci95.insert(name.clone(), q.ci95);
            }
        }
    }
    fit.method.push_str(&format!(
        "; intervals: the larger of the prediction errors' and the spread of {used} refits of the loop flown again with the noise fed back (parametric bootstrap; altimeter sigma {:.2e} m{})",
        sigma_h,
        sigma_v.map_or(String::new(), |s| format!(", speed sigma {s:.2e} m/s"))
    ));
    Ok(())
}
