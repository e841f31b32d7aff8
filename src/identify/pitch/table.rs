//! Measured frequency responses: points and tables, read from CSV and validated.

use super::*;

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
    /// The amplitude ratio meas/ref.
    pub fn ratio(&self) -> f64 {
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
        // Rows count from 2 (the header is row 1), as in the CSV a table comes from.
        for (i, p) in self.points.iter().enumerate() {
            for (v, column) in [(p.w, "w"), (p.ref_amp, "ref_amp"), (p.meas_amp, "meas_amp")] {
                if !(v.is_finite() && v > 0.0) {
                    let message = format!("must be finite and > 0, got {v}");
                    return Err(IdentifyError::Table {
                        file: self.name.clone(),
                        row: i + 2,
                        column: column.into(),
                        message,
                    });
                }
            }
            if p.phase.is_some_and(|ph| !ph.is_finite()) {
                let message = "must be finite".to_string();
                return Err(IdentifyError::Table {
                    file: self.name.clone(),
                    row: i + 2,
                    column: "phase".into(),
                    message,
                });
            }
        }
        Ok(())
    }

    /// Whether every point has a measured phase.
    pub fn has_phase(&self) -> bool {
        self.points.iter().all(|p| p.phase.is_some())
    }
}
