//! What the uploader says about a flight beside its data: the drone, the kp flown, notes, the
//! column mapping and the reference schedule, checked and parsed once when the log arrives.

use super::ReferenceSchedule;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What the uploader says about a flight, beside the data itself.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LogMeta {
    pub drone: Option<String>,
    /// The height gain the flight was flown with, when it was one of the kp experiments.
    pub kp: Option<f64>,
    pub notes: Option<String>,
    /// Role (`input`, `output`, ...) to column name: the defaults for fits and comparisons.
    #[serde(default)]
    pub mapping: BTreeMap<String, String>,
    /// The reference schedule flown, parsed from `value@time,...`.
    pub reference: Option<ReferenceSchedule>,
}

impl LogMeta {
    /// The column mapped to a role (`input`, `output`, ...).
    pub fn column(&self, role: &str) -> Option<&str> {
        self.mapping.get(role).map(String::as_str)
    }
}
