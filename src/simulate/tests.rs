//! Simulated responses against the closed-form responses of first- and second-order systems,
//! and the Padé approximants against their published coefficients.

use super::*;

fn tf(n: &[f64], d: &[f64]) -> TransferFunction {
    TransferFunction::new(n.to_vec(), d.to_vec()).expect("valid test system")
}

/// ZOH simulation of a step is exact at the samples: only rounding remains (~1e-15 per step,
/// growing at most linearly over a few thousand steps), so 1e-11 is a safe bound.
const EXACT: f64 = 1e-11;

#[test]
fn first_order_step_matches_one_minus_exponential() {
    let tau = 0.4;
    let t = time_grid(3.0, 0.01);
    let y = step_response(&tf(&[2.0], &[tau, 1.0]), &t)
        .expect("sim")
        .output;
    for (yk, tk) in y.iter().zip(&t) {
        assert!((yk - 2.0 * (1.0 - (-tk / tau).exp())).abs() < EXACT);
    }
}

/// Unit-step response of wn²/(s² + 2ζwn s + wn²), the textbook closed forms.
fn second_order(wn: f64, zeta: f64, t: f64) -> f64 {
    if zeta < 1.0 {
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        1.0 - (-zeta * wn * t).exp() * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin())
    } else if zeta == 1.0 {
        1.0 - (-wn * t).exp() * (1.0 + wn * t)
    } else {
        let r = (zeta * zeta - 1.0).sqrt();
        let (p1, p2) = (wn * (zeta - r), wn * (zeta + r));
        1.0 - (p2 * (-p1 * t).exp() - p1 * (-p2 * t).exp()) / (p2 - p1)
    }
}

#[test]
fn second_order_steps_match_closed_forms_for_all_damping_kinds() {
    let t = time_grid(8.0, 0.005);
    for zeta in [0.2, 0.7, 1.0, 2.5] {
        let wn = 3.0;
        let g = tf(&[wn * wn], &[1.0, 2.0 * zeta * wn, wn * wn]);
        let y = step_response(&g, &t).expect("sim").output;
        for (yk, tk) in y.iter().zip(&t) {
            let expect = second_order(wn, zeta, *tk);
            assert!(
                (yk - expect).abs() < EXACT,
                "zeta {zeta} t {tk}: {yk} vs {expect}"
            );
        }
    }
}

#[test]
fn whole_and_fractional_sample_delays_shift_the_step_exactly() {
    let dt = 0.01;
    let t = time_grid(2.0, dt);
    for delay in [0.05, 0.0537] {
        let g = tf(&[1.0], &[1.0, 1.0]).delayed(delay).expect("delay");
        let y = step_response(&g, &t).expect("sim").output;
        for (yk, tk) in y.iter().zip(&t) {
            let expect = if *tk < delay {
                0.0
            } else {
                1.0 - (-(tk - delay)).exp()
            };
            assert!((yk - expect).abs() < EXACT, "delay {delay} t {tk}");
        }
    }
}

#[test]
fn sinusoid_response_settles_to_the_frequency_response() {
    let g = tf(&[4.0, 8.0], &[1.0, 2.0, 9.0])
        .delayed(0.02)
        .expect("delay");
    let w = 5.0;
    let dt = 1e-3;
    let t = time_grid(20.0, dt);
    let u = sine_input(&t, 1.0, w, 0.0);
    let y = forced_response(&g, &t, &u, None).expect("sim").output;
    let fr = g.frequency_response(&[w]);
    // ZOH of a sinusoid is a sinusoid delayed by dt/2 and scaled by sinc(w dt/2) ≈ 1 − 1e-6.
    let (m, p) = (fr.magnitude[0], fr.phase[0] - w * dt / 2.0);
    for k in (t.len() - 2000)..t.len() {
        let expect = m * (w * t[k] + p).sin();
        assert!(
            (y[k] - expect).abs() < 1e-4 * m,
            "t {}: {} vs {}",
            t[k],
            y[k],
            expect
        );
    }
}

#[test]
fn impulse_of_a_second_order_system_matches_its_closed_form() {
    let (wn, zeta) = (2.0_f64, 0.3_f64);
    let g = tf(&[wn * wn], &[1.0, 2.0 * zeta * wn, wn * wn]);
    let t = time_grid(5.0, 0.01);
    let y = impulse_response(&g, &t).expect("sim").output;
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    for (yk, tk) in y.iter().zip(&t) {
        let expect = wn * wn / wd * (-zeta * wn * tk).exp() * (wd * tk).sin();
        assert!((yk - expect).abs() < EXACT);
    }
}

#[test]
fn initial_state_response_of_an_integrator_is_constant() {
    let g = tf(&[1.0], &[1.0, 0.0]);
    let t = time_grid(1.0, 0.1);
    let y = forced_response(&g, &t, &vec![0.0; t.len()], Some(&[2.5]))
        .expect("sim")
        .output;
    // Ad = e^0 = 1 up to a few ulps from the Padé solve; 10 steps of that stay below 1e-13.
    assert!(y.iter().all(|v| (v - 2.5).abs() < 1e-13), "{y:?}");
}

#[test]
fn pulse_response_is_a_step_minus_a_delayed_step() {
    let g = tf(&[3.0], &[1.0, 2.0, 3.0]);
    let t = time_grid(6.0, 0.02);
    let y = forced_response(&g, &t, &pulse_input(&t, 1.0, 0.5, 1.0), None)
        .expect("sim")
        .output;
    let s1 = step_response(&g.delayed(1.0).expect("d"), &t)
        .expect("sim")
        .output;
    let s2 = step_response(&g.delayed(1.5).expect("d"), &t)
        .expect("sim")
        .output;
    for k in 0..t.len() {
        assert!((y[k] - (s1[k] - s2[k])).abs() < EXACT);
    }
}

#[test]
fn non_uniform_grids_are_simulated_exactly() {
    let t: Vec<f64> = (0..300)
        .map(|k| k as f64 * 0.01 + 0.003 * ((k * 7 % 5) as f64))
        .collect();
    let g = tf(&[1.0], &[0.5, 1.0]).delayed(0.031).expect("d");
    let y = step_response(&g, &t).expect("sim").output;
    for (yk, tk) in y.iter().zip(&t) {
        let tau = tk - t[0] - 0.031;
        let expect = if tau < 0.0 {
            0.0
        } else {
            1.0 - (-tau / 0.5).exp()
        };
        assert!((yk - expect).abs() < EXACT, "t {tk}");
    }
}

#[test]
fn bad_signals_are_refused_with_their_index() {
    let g = tf(&[1.0], &[1.0, 1.0]);
    assert_eq!(
        forced_response(&g, &[0.0, 1.0], &[0.0], None),
        Err(SimError::LengthMismatch { time: 2, input: 1 })
    );
    assert_eq!(
        forced_response(&g, &[0.0, 0.0], &[0.0, 0.0], None),
        Err(SimError::BadTime {
            index: 1,
            value: 0.0
        })
    );
    assert!(matches!(
        forced_response(&g, &[0.0, 1.0], &[0.0, f64::NAN], None),
        Err(SimError::BadInput { index: 1, .. })
    ));
}

#[test]
fn pade_coefficients_match_matlab() {
    // MATLAB: [n,d] = pade(1, N)
    let (n1, d1) = pade(0.1, 1).expect("valid");
    assert_eq!((n1, d1), (vec![-1.0, 20.0], vec![1.0, 20.0]));
    let (n2, d2) = pade(1.0, 2).expect("valid");
    for (a, b) in n2
        .iter()
        .zip([1.0, -6.0, 12.0])
        .chain(d2.iter().zip([1.0, 6.0, 12.0]))
    {
        assert!((a - b).abs() < 1e-12);
    }
    let (n3, d3) = pade(1.0, 3).expect("valid");
    for (a, b) in n3
        .iter()
        .zip([-1.0, 12.0, -60.0, 120.0])
        .chain(d3.iter().zip([1.0, 12.0, 60.0, 120.0]))
    {
        assert!((a - b).abs() < 1e-10);
    }
    assert!(pade(-1.0, 2).is_err() && pade(1.0, 0).is_err());
}

#[test]
fn pade_approximant_is_all_pass_and_matches_the_delay_phase_at_low_frequency() {
    let g = tf(&[1.0], &[1.0])
        .delayed(0.2)
        .expect("d")
        .pade(4)
        .expect("pade");
    let fr = g.frequency_response(&[0.1, 1.0, 5.0]);
    for (k, w) in fr.omega.iter().enumerate() {
        assert!((fr.magnitude[k] - 1.0).abs() < 1e-12);
        // [4/4] error in phase is O((wT)^9): below 1e-6 for wT <= 1.
        assert!(
            (fr.phase[k] + 0.2 * w).abs() < 1e-6,
            "w {w}: {}",
            fr.phase[k]
        );
    }
}

#[test]
fn step_info_of_an_underdamped_pair_matches_the_closed_forms() {
    let (wn, zeta) = (2.0_f64, 0.3_f64);
    let g = tf(&[wn * wn], &[1.0, 2.0 * zeta * wn, wn * wn]);
    let t = time_grid(20.0, 1e-3);
    let y = step_response(&g, &t).expect("sim").output;
    let info = step_info(&t, &y, Some(1.0), 0.02).expect("changes");
    let os = 100.0 * (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp();
    let tp = std::f64::consts::PI / (wn * (1.0 - zeta * zeta).sqrt());
    // Sampling at 1 ms puts the peak within 1 ms and its value within (w dt)^2 ~ 1e-5.
    assert!((info.overshoot_percent - os).abs() < 1e-3, "{info:?}");
    assert!((info.peak_time - tp).abs() <= 1e-3);
    // Settling (2 %) is bounded by the envelope: 4/(zeta wn) ≈ 6.7 s.
    let ts = info.settling_time.expect("settles");
    assert!(ts > 4.0 && ts < 4.0 / (zeta * wn) + 0.1, "{ts}");
    assert!(info.rise_time.expect("rises") > 0.0);
}

#[test]
fn step_info_of_a_first_order_lag_has_the_textbook_rise_time() {
    let t = time_grid(10.0, 1e-3);
    let y = step_response(&tf(&[1.0], &[1.0, 1.0]), &t)
        .expect("sim")
        .output;
    let info = step_info(&t, &y, Some(1.0), 0.02).expect("changes");
    // 10-90 % rise of e^(-t): ln 9 = 2.1972 s; 2 % settling: ln 50 = 3.912 s.
    assert!((info.rise_time.expect("rises") - 9.0_f64.ln()).abs() < 1e-3);
    assert!((info.settling_time.expect("settles") - 50.0_f64.ln()).abs() < 2e-3);
    assert_eq!(info.overshoot_percent, 0.0);
}

#[test]
fn a_response_from_rest_starts_at_the_given_level_and_moves_by_the_input_change() {
    let tf = TransferFunction::new(vec![1.0], vec![1.0, 1.0]).expect("valid");
    let t: Vec<f64> = (0..200).map(|k| k as f64 * 0.05).collect();
    let u: Vec<f64> = t
        .iter()
        .map(|&x| if x >= 1.0 { 2.0 } else { 1.0 })
        .collect();
    let yhat = from_rest(&tf, &t, &u, 0.5).expect("simulates");
    assert_eq!(yhat[0], 0.5);
    // A unit step at 1 s through 1/(s+1): 0.5 + (1 − e^(−(t−1))) at 9.95 s; exact ZOH of a
    // step that falls on a sample, so to rounding.
    let exact = 0.5 + 1.0 - (-(t[199] - 1.0_f64)).exp();
    assert!((yhat[199] - exact).abs() < 1e-9, "{} vs {exact}", yhat[199]);
    assert_eq!(from_rest(&tf, &[], &[], 0.0), Err(SimError::Empty));
}

/// A grid with a decimal step is the decimal values' nearest doubles: each prints as the
/// decimal, and none is more than half an ulp of k·dt's exact value away (k·dt itself can be
/// one off: 35·0.01 is 0.35000000000000003). A step with no short decimal form is k·dt.
#[test]
fn a_decimal_step_gives_the_decimal_times() {
    for (t_end, dt, decimals) in [(10.0, 0.01, 2), (26.0, 0.065, 3), (1.0, 0.000125, 6)] {
        let t = time_grid(t_end, dt);
        assert_eq!(t.len(), (t_end / dt).round() as usize + 1);
        for (k, &v) in t.iter().enumerate() {
            let text = format!("{:.*}", decimals, k as f64 * dt);
            let written: f64 = text.parse().expect("a number");
            assert_eq!(v, written, "{dt}: point {k} is {v}, not {text}");
            let shortest = v.to_string();
            assert!(
                shortest.len() <= text.trim_end_matches('0').len().max(1) + 1,
                "{dt}: point {k} prints as {shortest}"
            );
        }
    }
    let third = 1.0 / 3.0;
    let t = time_grid(2.0, third);
    assert!(t.iter().enumerate().all(|(k, &v)| v == k as f64 * third));
}
