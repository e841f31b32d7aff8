//! The residual tests of a validation (MATLAB's `resid`): the residuals' autocorrelation and
//! their cross-correlation with the prewhitened input, each lag a marker, with the 99 % band.

use super::{dashed, MODEL, THEORY};
use crate::identify::validate::Validation;
use crate::plot::{Axis, Marker, Plot, Series, Svg};

/// The two correlation plots of one validation, ids `{id}-auto` and `{id}-cross`.
pub fn correlations(id: &str, v: &Validation) -> [Svg; 2] {
    let w = &v.whiteness;
    let lags: Vec<f64> = w.lags.iter().map(|&l| l as f64).collect();
    let auto = with_band(
        Plot::new(
            &format!("{id}-auto"),
            &format!(
                "Residual autocorrelation: p = {:.3}, {}",
                w.p_value,
                verdict(w.pass)
            ),
            Axis::linear("lag (samples)"),
            Axis::linear("autocorrelation"),
        ),
        &lags,
        &w.autocorr,
        w.bound_99,
    );
    let c = &v.cross_correlation;
    let lags: Vec<f64> = c.lags.iter().map(|&l| l as f64).collect();
    let cross = with_band(
        Plot::new(
            &format!("{id}-cross"),
            &format!(
                "Input-residual cross-correlation: p = {:.3}, {}",
                c.p_value,
                verdict(c.pass)
            ),
            Axis::linear("lag (samples; > 0: the input leads)"),
            Axis::linear("cross-correlation"),
        ),
        &lags,
        &c.values,
        c.bound_99,
    );
    [auto.to_svg(), cross.to_svg()]
}

fn verdict(pass: bool) -> &'static str {
    if pass {
        "pass"
    } else {
        "fail"
    }
}

fn with_band(plot: Plot, lags: &[f64], values: &[f64], bound: f64) -> Plot {
    let ends = vec![
        lags.first().copied().unwrap_or(0.0),
        lags.last().copied().unwrap_or(0.0),
    ];
    plot.size(540.0, 300.0)
        .with(dashed("99 % band", &ends, &[bound, bound], THEORY))
        .with(dashed("99 % band", &ends, &[-bound, -bound], THEORY).unlisted())
        .with(
            Series::markers(
                "correlation",
                lags.to_vec(),
                values.to_vec(),
                Marker::Circle,
            )
            .color(MODEL),
        )
}
