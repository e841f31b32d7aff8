//! What a stored model says in a few numbers: its key parameters by kind, its fitted
//! parameters with their intervals, the rational part of its system, and the theoretical model
//! the lab compares it with.

use crate::identify::Param;
use crate::model::height::{HeightLoop, HeightScheme};
use crate::model::pitch::PitchModel;
use crate::model::TransferFunction;
use crate::store::StoredModel;
use serde_json::Value;

/// A named quantity with its unit, for tables.
#[derive(Debug, Clone, PartialEq)]
pub struct Quantity {
    pub key: String,
    pub label: String,
    pub value: f64,
    pub unit: &'static str,
}

/// How a parameter of the fits is written, and its unit.
pub fn describe(key: &str) -> (String, &'static str) {
    let (label, unit) = match key {
        "mass_kg" | "mass" => ("m (mass)", "kg"),
        "kd" => ("kd (speed gain)", "N·s/m"),
        "kp" => ("kp (height gain)", "(m/s)/m"),
        "delay_s" | "delay" => ("T (delay)", "s"),
        "wn" => ("ωn", "rad/s"),
        "zeta" => ("ζ", ""),
        "k" => ("k (gain)", ""),
        "a" => ("a (zero at −a)", "1/s"),
        "kp_over_m" => ("kp/m", "1/s²"),
        "kd_over_m" => ("kd/m", "1/s"),
        "residual_rms" => ("residual RMS", "output unit"),
        k if k.starts_with("h0[") => return (format!("{k} (rest height)"), "m"),
        k if k.starts_with("y0[") => return (format!("{k} (rest output)"), ""),
        other => return (other.to_string(), ""),
    };
    (label.to_string(), unit)
}

/// A label without its explanation: `m` of `m (mass)`.
pub fn short(label: &str) -> &str {
    label.split(" (").next().unwrap_or(label)
}

fn quantity(key: &str, value: f64) -> Quantity {
    let (label, unit) = describe(key);
    Quantity {
        key: key.to_string(),
        label,
        value,
        unit,
    }
}

fn number(v: &Value, key: &str) -> Option<f64> {
    v.get(key).and_then(Value::as_f64)
}

/// The parameters a fit estimated, with their 95 % intervals.
pub fn params(model: &StoredModel) -> Vec<Param> {
    model
        .result
        .get("params")
        .and_then(|p| serde_json::from_value(p.clone()).ok())
        .unwrap_or_default()
}

/// The few numbers that tell models of a kind apart, for the models table.
pub fn key_params(model: &StoredModel) -> Vec<Quantity> {
    let r = &model.result;
    let pick = |source: &Value, keys: &[&str]| -> Vec<Quantity> {
        keys.iter()
            .filter_map(|k| number(source, k).map(|v| quantity(k, v)))
            .collect()
    };
    match model.kind.as_str() {
        "height" => pick(r, &["mass_kg", "kd", "delay_s"]),
        "pitch-sine" | "pitch-table" => pick(r, &["k", "a", "wn", "zeta", "delay_s"]),
        "theory-height" => pick(r.get("loop").unwrap_or(&Value::Null), &["mass", "kp", "kd"]),
        "theory-pitch" => pick(
            r.get("pitch").unwrap_or(&Value::Null),
            &["k", "a", "wn", "zeta"],
        ),
        "pitch-time" => match pitch_form(&rational_part(model)) {
            Some(p) => pitch_quantities(&p, model.tf.delay()),
            None => dominant(&model.tf),
        },
        _ => dominant(&model.tf),
    }
}

/// k, a, ωn, ζ of eq 48 read off a system with one zero and two complex poles.
pub fn pitch_form(tf: &TransferFunction) -> Option<PitchModel> {
    let (num, den) = (tf.num(), tf.den());
    let (&[k, ka], &[_, two_zeta_wn, wn2]) = (num, den) else {
        return None;
    };
    let wn = wn2.sqrt();
    (k != 0.0 && wn2 > 0.0).then(|| PitchModel {
        k,
        a: ka / k,
        wn,
        zeta: two_zeta_wn / (2.0 * wn),
        delay: tf.delay(),
    })
}

fn pitch_quantities(p: &PitchModel, delay: f64) -> Vec<Quantity> {
    vec![
        quantity("k", p.k),
        quantity("a", p.a),
        quantity("wn", p.wn),
        quantity("zeta", p.zeta),
        quantity("delay_s", delay),
    ]
}

/// The identified value of a quantity the theory table names, from the result or, for a
/// time-domain pitch fit, from its system's coefficients.
pub fn identified(model: &StoredModel, key: &str) -> Option<f64> {
    let direct = model
        .result
        .get(key)
        .and_then(|v| v.as_f64().or_else(|| v.get(0)?.as_f64()));
    direct.or_else(|| {
        pitch_quantities(&pitch_form(&rational_part(model))?, 0.0)
            .into_iter()
            .find(|q| q.key == key)
            .map(|q| q.value)
    })
}

/// ωn and ζ of the slowest complex pair (or the slowest pole), and the delay.
fn dominant(tf: &TransferFunction) -> Vec<Quantity> {
    let damping = tf.damping();
    let complex = damping
        .iter()
        .filter(|d| d.pole[1] > 0.0)
        .min_by(|a, b| a.wn.total_cmp(&b.wn));
    let slowest = complex.or_else(|| damping.iter().min_by(|a, b| a.wn.total_cmp(&b.wn)));
    let mut out: Vec<Quantity> = slowest
        .map(|d| vec![quantity("wn", d.wn), quantity("zeta", d.zeta)])
        .unwrap_or_default();
    if tf.delay() > 0.0 {
        out.push(quantity("delay_s", tf.delay()));
    }
    out
}

/// The model's rational part as the fit reports it (`num`, `den` beside `delay_s`), which for
/// a height loop with its delay inside is the loop without it; else the stored system's.
pub fn rational_part(model: &StoredModel) -> TransferFunction {
    let coefficients = |key: &str| -> Option<Vec<f64>> {
        serde_json::from_value(model.result.get(key)?.clone()).ok()
    };
    match (coefficients("num"), coefficients("den")) {
        (Some(num), Some(den)) => {
            TransferFunction::new(num, den).unwrap_or_else(|_| model.tf.rational())
        }
        _ => model.tf.rational(),
    }
}

/// The delay the model has, inside or outside its loop.
pub fn delay(model: &StoredModel) -> f64 {
    number(&model.result, "delay_s").unwrap_or(model.tf.delay())
}

/// A theoretical model shown beside an identified one, and what it is.
#[derive(Debug, Clone)]
pub struct Theory {
    pub name: String,
    pub description: String,
    pub tf: TransferFunction,
    pub params: Vec<Quantity>,
}

/// Height fits: the report's eq 41 (the inner-outer loop, figure 2a) built with
/// `HeightLoop` from the fitted m and kd at the kp flown, without delay. Pitch fits: the
/// report's own fit of Table 3 (eq 48, section 4.2). Other kinds have no theory to show.
pub fn theory(model: &StoredModel) -> Option<Theory> {
    let r = &model.result;
    match model.kind.as_str() {
        "height" => {
            let (mass, kd) = (number(r, "mass_kg")?, number(r, "kd")?);
            let kp = r.get("kp").and_then(|k| k.get(0)).and_then(Value::as_f64)?;
            let lp = HeightLoop::new(mass, kp, kd, HeightScheme::InnerOuter).ok()?;
            let (wn, zeta) = lp.wn_zeta();
            Some(Theory {
                name: "theory, eq 41".into(),
                description: "The report's eq 41, H/Href = (kp/m)/(s² + (kd/m)s + kp/m): the inner-outer height loop \
                              of figure 2(a) built by block algebra with the fitted m and kd at the kp flown, \
                              without the delay."
                    .into(),
                tf: lp.closed_loop().ok()?,
                params: vec![quantity("mass_kg", mass), quantity("kd", kd), quantity("kp", kp), quantity("wn", wn), quantity("zeta", zeta)],
            })
        }
        "pitch-sine" | "pitch-table" | "pitch-time" => {
            let p = PitchModel::REPORT;
            Some(Theory {
                name: "report, eq 48".into(),
                description: "The report's own fit of Table 3 (section 4.2), G(s) = k(s + a)/(s² + 2ζωn s + ωn²) (eq 48), \
                              with k = 1.8838, a = 2.8285, ωn = 3.4057 rad/s, ζ = 0.4872 and no delay."
                    .into(),
                tf: p.transfer_function().ok()?,
                params: vec![quantity("k", p.k), quantity("a", p.a), quantity("wn", p.wn), quantity("zeta", p.zeta)],
            })
        }
        _ => None,
    }
}

/// The height loop's m, kd and kp, from a height fit or a theoretical height model.
pub fn height_loop(model: &StoredModel) -> Option<(f64, f64, f64)> {
    let r = &model.result;
    match model.kind.as_str() {
        "height" => Some((
            number(r, "mass_kg")?,
            number(r, "kd")?,
            r.get("kp")?.get(0)?.as_f64()?,
        )),
        "theory-height" => {
            let lp = r.get("loop")?;
            Some((number(lp, "mass")?, number(lp, "kd")?, number(lp, "kp")?))
        }
        _ => None,
    }
}
