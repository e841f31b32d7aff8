//! Tests of the quadrotor physics against the report's closed forms and identities.

use super::*;

const EPS: f64 = f64::EPSILON;

fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

fn transpose(a: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| a[j][i]))
}

fn det(a: &Mat3) -> f64 {
    a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn flat3(m: &Mat3) -> Vec<f64> {
    m.iter().flatten().copied().collect()
}

/// Deterministic "random-ish" attitudes spread over the allowed range, pitch inside ±90°.
fn sample_attitudes() -> Vec<Vec3> {
    (0..25)
        .map(|k| {
            let t = k as f64;
            [
                (1.3 * t + 0.2).sin() * 3.0,
                (0.7 * t + 0.5).sin() * 1.5,
                (2.9 * t - 0.4).cos() * 3.1,
            ]
        })
        .collect()
}

fn identity() -> Mat3 {
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
}

// Products of a few rounded sines and cosines: a few ulps of error, so 1e-14 is ample.
const ROTATION_TOL: f64 = 1e-14;

#[test]
fn rotation_is_orthonormal_with_unit_determinant_for_several_angles() {
    for lambda in sample_attitudes() {
        let r = rotation(lambda);
        let rtr = mat_mul(&transpose(&r), &r);
        assert!(max_abs_diff(&flat3(&rtr), &flat3(&identity())) < ROTATION_TOL);
        assert!((det(&r) - 1.0).abs() < ROTATION_TOL, "det {}", det(&r));
    }
}

#[test]
fn rotation_equals_the_product_rz_ry_rx() {
    for [phi, theta, psi] in sample_attitudes() {
        let product = mat_mul(&rot_z(psi), &mat_mul(&rot_y(theta), &rot_x(phi)));
        let r = rotation([phi, theta, psi]);
        assert!(max_abs_diff(&flat3(&r), &flat3(&product)) < ROTATION_TOL);
    }
}

#[test]
fn the_printed_eq_2_is_not_a_rotation_which_confirms_the_typos() {
    let (phi, theta, psi): (f64, f64, f64) = (0.3, -0.4, 0.9);
    let (sf, cf, st, ct, sp, cp) = (
        phi.sin(),
        phi.cos(),
        theta.sin(),
        theta.cos(),
        psi.sin(),
        psi.cos(),
    );
    let printed = [
        [ct * cp, sf * st * cp - ct * sp, cf * st * cp + st * sp],
        [ct * sp, sf * st * sp + ct * cp, cf * st * sp - sf * cp],
        [-st, sf * ct, cf * ct],
    ];
    assert!((det(&printed) - 1.0).abs() > 1e-3);
}

#[test]
fn euler_rate_matrix_is_identity_at_zero_roll_and_pitch_for_any_yaw() {
    for psi in [0.0, 0.8, -2.5] {
        let q = euler_rate_matrix([0.0, 0.0, psi]);
        assert_eq!(q, identity());
    }
}

#[test]
fn euler_rates_from_q_reproduce_r_dot_equals_r_times_s_of_omega() {
    // Central difference of R along λ̇ = Q ω; O(h²) truncation with h = 1e-5 is ~1e-10 and
    // rounding ~ε/h ~ 1e-11, so 1e-8 leaves a wide margin.
    let h = 1e-5;
    let omega = [0.3, -0.7, 0.45];
    for lambda in sample_attitudes() {
        let rate = mat_vec(&euler_rate_matrix(lambda), &omega);
        let at = |s: f64| rotation([0, 1, 2].map(|i| lambda[i] + s * rate[i]));
        let (rp, rm) = (at(h), at(-h));
        let r_dot: Vec<f64> = flat3(&rp)
            .iter()
            .zip(flat3(&rm))
            .map(|(a, b)| (a - b) / (2.0 * h))
            .collect();
        let expected = mat_mul(&rotation(lambda), &skew(omega));
        assert!(max_abs_diff(&r_dot, &flat3(&expected)) < 1e-8);
    }
}

#[test]
fn skew_gives_the_cross_product_and_is_antisymmetric() {
    let (a, b) = ([0.3, -1.2, 2.5], [-0.7, 0.4, 1.9]);
    let sab = mat_vec(&skew(a), &b);
    let expected = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    // Same products summed in another order: at most an ulp or two of O(1) values.
    assert!(max_abs_diff(&sab, &expected) < 8.0 * EPS);
    let s = skew(a);
    let minus_st = transpose(&s).map(|row| row.map(|v| -v));
    assert_eq!(s, minus_st);
}

fn mat44_mul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..4).map(|k| a[i][k] * b[k][j]).sum()))
}

#[test]
fn mixer_times_its_printed_inverse_is_the_identity_both_ways() {
    // Each entry is a sum of four products of O(1) terms; relative error a few ε, so 1e-12.
    for (b, c) in [(0.1785, 0.02), (1.0, 1.0), (0.05, 0.3), (2.0, 1e-3)] {
        let (l, l_inv) = (mixer(b, c), mixer_inverse(b, c).expect("valid b, c"));
        for prod in [mat44_mul(&l, &l_inv), mat44_mul(&l_inv, &l)] {
            for (i, row) in prod.iter().enumerate() {
                for (j, v) in row.iter().enumerate() {
                    let expected = if i == j { 1.0 } else { 0.0 };
                    assert!((v - expected).abs() < 1e-12, "b={b} c={c} ({i},{j}) = {v}");
                }
            }
        }
    }
}

#[test]
fn moment_matrix_p_equals_rows_two_to_four_of_the_mixer() {
    let p = QuadrotorParams::default();
    let f_t = [1.1, 0.9, 1.3, 0.7];
    let u = input_from_thrusts(&p, f_t);
    let n = body_moment(&p, f_t);
    assert_eq!([u[1], u[2], u[3]], n);
    assert_eq!(u[0], f_t.iter().sum::<f64>());
}

#[test]
fn thrusts_from_input_inverts_input_from_thrusts() {
    let p = QuadrotorParams::default();
    let u = [4.2, 0.01, -0.02, 0.003];
    let f_t = thrusts_from_input(&p, u).expect("valid parameters");
    // Entries of u/b and u/c reach ~1; relative 1e-12 on O(1) values.
    assert!(max_abs_diff(&input_from_thrusts(&p, f_t), &u) < 1e-12);
}

#[test]
fn body_force_at_level_attitude_is_weight_minus_total_thrust() {
    let p = QuadrotorParams::default();
    let f_t = [1.0, 1.1, 0.9, 1.2];
    let f = body_force(&p, [0.0, 0.0, 1.2], f_t);
    assert_eq!(f[0], 0.0);
    assert_eq!(f[1], 0.0);
    assert!((f[2] - (p.weight() - 4.2)).abs() < 1e-14);
}

#[test]
fn body_prime_force_and_moment_are_rz45_times_the_body_ones() {
    // Eq 9 turns only gravity; this checks that equals turning the whole force.
    let p = QuadrotorParams::default();
    let (lambda, f_t) = ([0.2, -0.3, 1.0], [1.0, 1.1, 0.9, 1.2]);
    let whole = mat_vec(&RZ_45, &body_force(&p, lambda, f_t));
    assert!(max_abs_diff(&body_prime_force(&p, lambda, f_t), &whole) < 1e-14);
    let moment = mat_vec(&RZ_45, &body_moment(&p, f_t));
    assert_eq!(body_prime_moment(&p, f_t), moment);
}

#[test]
fn validate_refuses_non_positive_or_non_finite_parameters() {
    assert_eq!(QuadrotorParams::default().validate(), Ok(()));
    let bad = [0.0, -1.0, f64::NAN, f64::INFINITY];
    for value in bad {
        for k in 0..7 {
            let mut p = QuadrotorParams::default();
            let field = match k {
                0 => &mut p.mass,
                1 => &mut p.gravity,
                2 => &mut p.jxx,
                3 => &mut p.jyy,
                4 => &mut p.jzz,
                5 => &mut p.arm_length,
                _ => &mut p.torque_coefficient,
            };
            *field = value;
            assert!(matches!(
                p.validate(),
                Err(QuadrotorError::InvalidParameter { .. })
            ));
        }
    }
}

#[test]
fn mixer_inverse_refuses_a_zero_arm_or_torque_coefficient() {
    assert!(mixer_inverse(0.0, 0.02).is_err());
    assert!(mixer_inverse(0.18, 0.0).is_err());
    assert!(mixer_inverse(f64::NAN, 0.02).is_err());
}

#[test]
fn hover_trim_is_the_weight_with_zero_roll_and_pitch() {
    let p = QuadrotorParams::default();
    for yaw in [0.0, 0.7, -2.0] {
        let t = trim(&p, [0.0; 3], yaw).expect("hover is feasible");
        assert_eq!(t.thrust, p.weight());
        assert_eq!((t.roll, t.pitch), (0.0, 0.0));
    }
    let (_, u0) = hover(&p, [1.0, 2.0, -3.0], 0.4);
    assert_eq!(u0, [p.weight(), 0.0, 0.0, 0.0]);
}

#[test]
fn hover_state_holds_the_position_in_body_axes_with_the_transpose_of_rz() {
    let p = QuadrotorParams::default();
    let p0 = [1.0, 2.0, -3.0];
    let (x0, _) = hover(&p, p0, 0.9);
    assert!(max_abs_diff(&inertial_state(&x0)[0..3], &p0) < 1e-14);
    let printed = mat_vec(&rot_z(0.9), &p0);
    assert!(
        max_abs_diff(&x0[0..3], &printed) > 0.1,
        "eq 20's Rz(ψ0) p0 would differ"
    );
}

#[test]
fn trim_reproduces_the_commanded_acceleration_through_eq_12() {
    // Residual of eq 12 with the trimmed T, φ, θ. Terms are O(g) ~ 10 and pass through a
    // few trigonometric functions: a few ulps of 10, so 1e-12 is generous.
    let p = QuadrotorParams::default();
    let accels = [
        [1.0, 0.0, 0.0],
        [0.0, -2.0, 0.0],
        [3.0, 4.0, -5.0],
        [-2.5, 1.5, 4.0],
        [8.0, -6.0, 9.0],
    ];
    for accel in accels {
        for yaw in [0.0, 0.6, -1.9, 3.0] {
            let t = trim(&p, accel, yaw).expect("z̈ < g is feasible");
            let r = rotation([t.roll, t.pitch, yaw]);
            let pdd = [0, 1, 2]
                .map(|i| (if i == 2 { p.gravity } else { 0.0 }) - t.thrust / p.mass * r[i][2]);
            assert!(
                max_abs_diff(&pdd, &accel) < 1e-12,
                "{accel:?} yaw {yaw}: {pdd:?}"
            );
            let needed = sub3(&[0.0, 0.0, p.gravity], &accel);
            let norm = needed.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!((t.thrust - p.mass * norm).abs() < 1e-12);
        }
    }
}

#[test]
fn trim_refuses_a_downward_acceleration_of_g_or_more() {
    let p = QuadrotorParams::default();
    for z_dd in [p.gravity, p.gravity + 1.0] {
        assert!(matches!(
            trim(&p, [0.5, 0.0, z_dd], 0.0),
            Err(QuadrotorError::InfeasibleTrim { .. })
        ));
    }
    assert!(trim(&p, [f64::NAN, 0.0, 0.0], 0.0).is_err());
}

fn hover_points() -> Vec<(Vec3, f64)> {
    vec![
        ([0.0; 3], 0.0),
        ([0.0; 3], 1.1),
        ([1.5, -2.0, -3.0], 0.0),
        ([1.5, -2.0, -3.0], -2.3),
    ]
}

#[test]
fn both_dynamics_are_exactly_zero_at_hover() {
    let p = QuadrotorParams::default();
    for (p0, psi0) in hover_points() {
        let (x0, u0) = hover(&p, p0, psi0);
        assert_eq!(dynamics(&p, &x0, &u0), [0.0; 12]);
        assert_eq!(dynamics_inertial(&p, &inertial_state(&x0), &u0), [0.0; 12]);
    }
}

// Central differences with h = 1e-6: truncation O(h²)|g'''| ~ 1e-12 · g ~ 1e-11 and
// rounding O(ε|g|/h) ~ 2e-16 · 10 / 1e-6 ~ 2e-9, so 1e-6 is a safe bound that still catches
// any wrong entry (the smallest non-zero entry, 1/m ~ 2.4, is far larger).
const JACOBIAN_TOL: f64 = 1e-6;

fn assert_linearizations_close(num: &Linearization, ana: &Linearization) {
    for i in 0..12 {
        assert!(
            max_abs_diff(&num.a[i], &ana.a[i]) < JACOBIAN_TOL,
            "A row {i}"
        );
        assert!(
            max_abs_diff(&num.b[i], &ana.b[i]) < JACOBIAN_TOL,
            "B row {i}"
        );
    }
}

#[test]
fn numerical_jacobian_matches_the_report_a_and_b_at_hover_at_the_origin() {
    let p = QuadrotorParams::default();
    let report = linearize_analytic(&p).expect("valid parameters");
    for psi0 in [0.0, 1.1, -2.3] {
        let (x0, u0) = hover(&p, [0.0; 3], psi0);
        let num = linearize_numerical(&p, &x0, &u0, 1e-6).expect("valid point");
        assert_linearizations_close(&num, &report);
    }
}

#[test]
fn away_from_the_origin_the_jacobian_gains_the_skew_of_the_body_position() {
    let p = QuadrotorParams::default();
    let report = linearize_analytic(&p).expect("valid parameters");
    for (p0, psi0) in hover_points() {
        let (x0, u0) = hover(&p, p0, psi0);
        let num = linearize_numerical(&p, &x0, &u0, 1e-6).expect("valid point");
        let ana = linearize_analytic_at(&p, p0, psi0).expect("valid point");
        assert_linearizations_close(&num, &ana);
        let sp = skew([x0[0], x0[1], x0[2]]);
        for (i, sp_row) in sp.iter().enumerate() {
            for (j, sp_ij) in sp_row.iter().enumerate() {
                let extra = num.a[POSITION + i][RATES + j] - report.a[POSITION + i][RATES + j];
                assert!((extra - sp_ij).abs() < JACOBIAN_TOL);
            }
        }
    }
}

#[test]
fn the_linear_model_encodes_the_transfer_function_chains_of_eq_37() {
    let p = QuadrotorParams::default();
    let lin = linearize_analytic(&p).expect("valid parameters");
    let (x, u, z, w) = (0, 3, 2, 5);
    let (y, v, phi, theta, pq, qq) = (1, 4, 6, 7, 9, 10);
    // G_x = X/U · U/Θ · Θ/Q · Q/N_y = (1/s)(-g/s)(1/s)(1/(Jyy s)).
    assert_eq!(lin.a[x][u], 1.0);
    assert_eq!(lin.a[u][theta], -p.gravity);
    assert_eq!(lin.a[theta][qq], 1.0);
    assert_eq!(lin.b[qq][2], 1.0 / p.jyy);
    // G_y = (1/s)(g/s)(1/s)(1/(Jxx s)); G_z = (1/s)(-1/(m s)).
    assert_eq!(
        lin.a[y][v] * lin.a[v][phi] * lin.a[phi][pq] * lin.b[pq][1],
        p.gravity / p.jxx
    );
    assert_eq!(lin.a[z][w] * lin.b[w][0], -1.0 / p.mass);
}

#[test]
fn hover_with_the_hover_input_stays_at_hover_for_ten_seconds() {
    let p = QuadrotorParams::default();
    for (p0, psi0) in hover_points() {
        let (x0, u0) = hover(&p, p0, psi0);
        let traj = simulate(&p, &x0, |_| u0, 10.0, 0.01).expect("regular flight");
        assert_eq!(traj.times.len(), 1001);
        assert!((traj.times[1000] - 10.0).abs() < 1e-12);
        for x in &traj.states {
            assert!(max_abs_diff(x, &x0) < 1e-12);
        }
    }
}

#[test]
fn a_thrust_step_raises_the_height_as_delta_t_t_squared_over_two_m() {
    // With no torque the attitude stays level, so the vertical channel is exactly linear:
    // constant acceleration ΔT/m, which RK4 integrates exactly. Only rounding remains
    // (~1e3 steps × ε × 0.05 m), hence 1e-12 m.
    let p = QuadrotorParams::default();
    let delta_t = 0.01 * p.weight();
    let (x0, u0) = hover(&p, [0.5, -1.0, -2.0], 0.8);
    let u = [u0[0] + delta_t, 0.0, 0.0, 0.0];
    let traj = simulate(&p, &x0, |_| u, 1.0, 1e-3).expect("regular flight");
    let h0 = height(&x0);
    for (t, x) in traj.times.iter().zip(&traj.states) {
        let expected = delta_t * t * t / (2.0 * p.mass);
        assert!((height(x) - h0 - expected).abs() < 1e-12, "t = {t}");
    }
}

/// Nonlinear response to a torque pulse of `amplitude` on input `channel` for `pulse` s.
fn torque_pulse(channel: usize, amplitude: f64, pulse: f64, dt: f64, t_end: f64) -> Trajectory {
    let p = QuadrotorParams::default();
    let (x0, u0) = hover(&p, [0.0; 3], 0.0);
    let n_pulse = (pulse / dt).round() as usize;
    let inputs: Vec<[f64; 4]> = (0..(t_end / dt).round() as usize)
        .map(|k| {
            let mut u = u0;
            if k < n_pulse {
                u[channel] = amplitude;
            }
            u
        })
        .collect();
    simulate_samples(&p, &x0, &inputs, dt).expect("small perturbation stays regular")
}

/// `gain/24 · (t⁴ - (t-τ)₊⁴)`: an s⁻⁴ chain driven by a unit pulse of length τ.
fn s4_pulse_response(gain: f64, pulse: f64, t: f64) -> f64 {
    let late = (t - pulse).max(0.0);
    gain / 24.0 * (t.powi(4) - late.powi(4))
}

// The angles stay below ~7e-4 rad; the neglected terms are sin θ - θ ~ θ³/6, a relative
// error ~θ²/6 < 1e-7. RK4 is exact on the quartic linear response, so 1e-6 relative holds.
const SMALL_ANGLE_REL_TOL: f64 = 1e-6;

#[test]
fn a_small_pitch_torque_pulse_moves_x_along_the_minus_g_over_jyy_s4_chain() {
    let p = QuadrotorParams::default();
    let (amplitude, pulse) = (1e-5, 0.1);
    let traj = torque_pulse(2, amplitude, pulse, 1e-3, 2.0);
    let theta_max = traj
        .states
        .iter()
        .map(|x| x[ATTITUDE + 1].abs())
        .fold(0.0, f64::max);
    assert!(theta_max < 1e-3 && theta_max > 1e-4, "θ max {theta_max}");
    for (t, x) in traj
        .times
        .iter()
        .zip(&traj.states)
        .filter(|(t, _)| **t >= 0.2)
    {
        let linear = s4_pulse_response(-p.gravity * amplitude / p.jyy, pulse, *t);
        let x_nl = inertial_state(x)[0];
        assert!(
            (x_nl - linear).abs() <= SMALL_ANGLE_REL_TOL * linear.abs(),
            "t = {t}"
        );
    }
}

#[test]
fn a_small_roll_torque_pulse_moves_y_along_the_g_over_jxx_s4_chain() {
    let p = QuadrotorParams::default();
    let (amplitude, pulse) = (1e-5, 0.1);
    let traj = torque_pulse(1, amplitude, pulse, 1e-3, 2.0);
    for (t, x) in traj
        .times
        .iter()
        .zip(&traj.states)
        .filter(|(t, _)| **t >= 0.2)
    {
        let linear = s4_pulse_response(p.gravity * amplitude / p.jxx, pulse, *t);
        let y_nl = inertial_state(x)[1];
        assert!(
            (y_nl - linear).abs() <= SMALL_ANGLE_REL_TOL * linear.abs(),
            "t = {t}"
        );
    }
}

#[test]
fn body_and_inertial_models_describe_the_same_motion() {
    let p = QuadrotorParams::default();
    let x1_0 = [
        1.0, -2.0, -3.0, 0.5, -0.3, 0.2, 0.1, -0.2, 0.5, 0.3, -0.1, 0.2,
    ];
    let x0 = body_state(&x1_0);
    let w = p.weight();
    let inputs = move |t: f64| {
        [
            w * (1.0 + 0.1 * t.sin()),
            2e-3 * (3.0 * t).cos(),
            -1e-3 * t.sin(),
            5e-4,
        ]
    };
    let body = simulate(&p, &x0, inputs, 2.0, 1e-3).expect("regular flight");
    let inertial = simulate_inertial(&p, &x1_0, inputs, 2.0, 1e-3).expect("regular flight");
    // Both are RK4 with h = 1e-3 on the same motion in different coordinates: each has a
    // global error ~C h⁴ with C of order the state's 5th derivative (~1-10 here), i.e.
    // ~1e-11 m; 1e-8 m bounds their difference with margin.
    for (xb, x1) in body.states.iter().zip(&inertial.states) {
        assert!(max_abs_diff(&inertial_state(xb)[0..6], &x1[0..6]) < 1e-8);
        assert!(max_abs_diff(&xb[6..12], &x1[6..12]) < 1e-8);
    }
}

#[test]
fn body_and_inertial_state_maps_are_inverse() {
    let x = [
        1.0, -2.0, -3.0, 0.5, -0.3, 0.2, 0.1, -0.2, 0.5, 0.3, -0.1, 0.2,
    ];
    assert!(max_abs_diff(&body_state(&inertial_state(&x)), &x) < 1e-14);
}

#[test]
fn simulate_ends_exactly_on_t_end_when_it_is_not_a_whole_number_of_steps() {
    let p = QuadrotorParams::default();
    let (x0, u0) = hover(&p, [0.0; 3], 0.0);
    let traj = simulate(&p, &x0, |_| u0, 0.105, 0.01).expect("regular flight");
    assert_eq!(traj.times.len(), 12);
    assert_eq!(traj.times.last().copied(), Some(0.105));
}

#[test]
fn simulate_refuses_bad_steps_and_parameters() {
    let p = QuadrotorParams::default();
    let (x0, u0) = hover(&p, [0.0; 3], 0.0);
    for dt in [0.0, -1.0, f64::NAN] {
        assert!(matches!(
            simulate(&p, &x0, |_| u0, 1.0, dt),
            Err(QuadrotorError::InvalidStep { .. })
        ));
    }
    assert!(matches!(
        simulate(&p, &x0, |_| u0, 1e9, 1e-3),
        Err(QuadrotorError::TooManySteps { .. })
    ));
    let bad = QuadrotorParams { mass: 0.0, ..p };
    assert!(simulate_samples(&bad, &x0, &[u0], 0.01).is_err());
    let nan_input = [f64::NAN, 0.0, 0.0, 0.0];
    assert!(matches!(
        simulate_samples(&p, &x0, &[nan_input], 0.01),
        Err(QuadrotorError::NonFinite { .. })
    ));
}

#[test]
fn simulate_reports_the_pitch_singularity_instead_of_running_on() {
    let p = QuadrotorParams::default();
    let (x0, u0) = hover(&p, [0.0; 3], 0.0);
    let flip = [u0[0], 0.0, 0.05, 0.0];
    let result = simulate(&p, &x0, |_| flip, 5.0, 1e-3);
    assert!(
        matches!(result, Err(QuadrotorError::Singular { .. })),
        "{result:?}"
    );
}
