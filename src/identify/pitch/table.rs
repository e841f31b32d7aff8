//! Measured frequency responses: points and tables, read from CSV and validated, and the
//! pitch fit of a table.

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
    /// The sample time (s) of a point read off samples against the sampled reference: its
    /// model is then the held input's exact discrete-time response at e^(jω·dt); absent, the
    /// continuous G(jω).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_time: Option<f64>,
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
    /// Reads a CSV of a measured frequency response: the frequency as `w` (rad/s) or `f_hz`
    /// (Hz); the magnitude as `ref_amp` and `meas_amp`, or as `magnitude_db` (of meas/ref, as
    /// analysers export it); optionally the phase as `phase` (rad) or `phase_deg`.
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
        let cols = Columns::find(&header).map_err(|(c, m)| bad(1, &c, m))?;
        let mut points = Vec::new();
        for (i, rec) in rdr.records().enumerate() {
            let row = i + 2;
            let rec = rec.map_err(|e| bad(row, "-", e.to_string()))?;
            points.push(cols.point(&rec, &|column, message| bad(row, column, message))?);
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
    let mut table = table.clone();
    if opts.sampled {
        let Some(dt) = opts.sample_time else {
            return Err(IdentifyError::InvalidOption {
                name: "sampled",
                message: "needs sample_time, the period the points were sampled at".into(),
            });
        };
        for p in &mut table.points {
            p.sample_time = Some(dt);
        }
    }
    let weights = vec![1.0; table.points.len()];
    fit_points(
        &table,
        weights,
        opts.fit,
        opts.delay,
        opts.max_iterations,
        vec![],
    )
}

/// How a table's magnitude is given.
enum Magnitude<'h> {
    Amplitudes((usize, &'h str), (usize, &'h str)),
    Decibels((usize, &'h str)),
}

/// Where a table's columns are, by name, with their units' factors to rad/s and rad.
struct Columns<'h> {
    frequency: (usize, &'h str),
    rad_per_unit: f64,
    magnitude: Magnitude<'h>,
    phase: Option<((usize, &'h str), f64)>,
}

impl<'h> Columns<'h> {
    /// The point of one CSV record; `bad(column, message)` is the error naming its row.
    fn point(
        &self,
        rec: &csv::StringRecord,
        bad: &dyn Fn(&str, String) -> IdentifyError,
    ) -> Result<FreqPoint, IdentifyError> {
        let num = |(j, n): (usize, &str)| -> Result<f64, IdentifyError> {
            let s = rec.get(j).ok_or_else(|| bad(n, "missing value".into()))?;
            let v: f64 = s
                .parse()
                .map_err(|_| bad(n, format!("not a number: {s:?}")))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(bad(n, format!("not finite: {s}")))
            }
        };
        let positive = |c: (usize, &str)| -> Result<f64, IdentifyError> {
            let v = num(c)?;
            if v <= 0.0 {
                return Err(bad(c.1, format!("must be > 0, got {v}")));
            }
            Ok(v)
        };
        let w = positive(self.frequency)? * self.rad_per_unit;
        let (ref_amp, meas_amp) = match self.magnitude {
            Magnitude::Amplitudes(r, m) => (positive(r)?, positive(m)?),
            Magnitude::Decibels(c) => (1.0, 10f64.powf(num(c)? / 20.0)),
        };
        let phase = self
            .phase
            .map(|(c, scale)| num(c).map(|v| v * scale))
            .transpose()?;
        Ok(FreqPoint {
            w,
            ref_amp,
            meas_amp,
            phase,
            sample_time: None,
        })
    }

    /// The columns of a header, or (columns, message) naming what is missing or doubled.
    fn find(header: &'h [String]) -> Result<Self, (String, String)> {
        let col = |n: &'h str| header.iter().position(|h| h == n).map(|j| (j, n));
        let one_of = |a: &'h str, b: &'h str, needed: bool| match (col(a), col(b)) {
            (Some(_), Some(_)) => Err((
                format!("{a}, {b}"),
                format!("both given; keep one (the header has {header:?})"),
            )),
            (None, None) if needed => Err((format!("{a} or {b}"), missing(header))),
            (x, y) => Ok((x, y)),
        };
        let frequency = match one_of("w", "f_hz", true)? {
            (Some(c), _) => (c, 1.0),
            (_, Some(c)) => (c, 2.0 * std::f64::consts::PI),
            _ => unreachable!("one_of with needed returns a column"),
        };
        let amplitudes = match (col("ref_amp"), col("meas_amp")) {
            (Some(r), Some(m)) => Some(Magnitude::Amplitudes(r, m)),
            _ => None,
        };
        let magnitude = match (amplitudes, col("magnitude_db")) {
            (Some(_), Some(_)) => {
                return Err((
                    "ref_amp, meas_amp, magnitude_db".into(),
                    format!(
                        "amplitudes and decibels both given; keep one (the header has {header:?})"
                    ),
                ))
            }
            (Some(m), None) => m,
            (None, Some(c)) => Magnitude::Decibels(c),
            (None, None) => {
                return Err(("ref_amp, meas_amp or magnitude_db".into(), missing(header)))
            }
        };
        let phase = match one_of("phase", "phase_deg", false)? {
            (Some(c), _) => Some((c, 1.0)),
            (_, Some(c)) => Some((c, std::f64::consts::PI / 180.0)),
            _ => None,
        };
        Ok(Self {
            frequency: frequency.0,
            rad_per_unit: frequency.1,
            magnitude,
            phase,
        })
    }
}

fn missing(header: &[String]) -> String {
    format!(
        "missing column(s): a table needs w, ref_amp, meas_amp[, phase] (or f_hz for w, magnitude_db for the amplitudes, phase_deg for phase); the header has {header:?}"
    )
}
