//! A piecewise-constant reference schedule written as `value@time` pairs: `"0@0,1@5,1.5@15"`.
//!
//! The value holds from its time until the next pair's time. Before the first time the
//! schedule has its first value (a reference is taken to have been there all along); at a
//! NaN time it is NaN. Times must be finite and strictly increasing, values finite.

use super::number;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::str::FromStr;

/// One `value@time` pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// From this time on (seconds) ...
    pub time: f64,
    /// ... the reference has this value.
    pub value: f64,
}

/// At least one step, times strictly increasing (enforced by construction).
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceSchedule {
    steps: Vec<Step>,
}

/// Why a schedule text or step list is not a schedule; `index` is the 1-based item.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScheduleError {
    /// No item at all.
    #[error("empty schedule: expected value@time pairs such as 0@0,1@5")]
    Empty,
    /// An item without the `value@time` separator.
    #[error("item {index} '{item}' has no '@' (expected value@time)")]
    MissingAt { index: usize, item: String },
    /// A value or time that does not parse as a number.
    #[error("item {index} '{item}': {part} '{text}' is not a number")]
    NonNumeric {
        index: usize,
        item: String,
        part: &'static str,
        text: String,
    },
    /// A value or time that is NaN or infinite.
    #[error("item {index} '{item}': {part} is not finite")]
    NonFinite {
        index: usize,
        item: String,
        part: &'static str,
    },
    /// A time not after the previous item's.
    #[error("item {index} '{item}': time {time} does not come after the previous time {previous}")]
    NotIncreasing {
        index: usize,
        item: String,
        previous: f64,
        time: f64,
    },
}

impl ScheduleError {
    /// A stable snake_case name of the variant.
    pub fn code(&self) -> &'static str {
        match self {
            ScheduleError::Empty => "schedule_empty",
            ScheduleError::MissingAt { .. } => "schedule_missing_at",
            ScheduleError::NonNumeric { .. } => "schedule_non_numeric",
            ScheduleError::NonFinite { .. } => "schedule_non_finite",
            ScheduleError::NotIncreasing { .. } => "schedule_not_increasing",
        }
    }
}

impl ReferenceSchedule {
    /// Parses `value@time` items separated by commas (white space around items and numbers
    /// is ignored).
    pub fn parse(text: &str) -> Result<ReferenceSchedule, ScheduleError> {
        if text.trim().is_empty() {
            return Err(ScheduleError::Empty);
        }
        let steps = text
            .split(',')
            .enumerate()
            .map(|(i, item)| parse_item(i + 1, item.trim()))
            .collect::<Result<Vec<Step>, _>>()?;
        ReferenceSchedule::new(steps)
    }

    /// Checks a list of steps (non-empty, finite, times strictly increasing).
    pub fn new(steps: Vec<Step>) -> Result<ReferenceSchedule, ScheduleError> {
        if steps.is_empty() {
            return Err(ScheduleError::Empty);
        }
        for (i, s) in steps.iter().enumerate() {
            let item = || format!("{}@{}", s.value, s.time);
            for (part, x) in [("value", s.value), ("time", s.time)] {
                if !x.is_finite() {
                    let (index, item) = (i + 1, item());
                    return Err(ScheduleError::NonFinite { index, item, part });
                }
            }
            if let Some(prev) = i.checked_sub(1).and_then(|j| steps.get(j)) {
                if s.time <= prev.time {
                    return Err(ScheduleError::NotIncreasing {
                        index: i + 1,
                        item: item(),
                        previous: prev.time,
                        time: s.time,
                    });
                }
            }
        }
        Ok(ReferenceSchedule { steps })
    }

    /// The steps, in time order.
    pub fn steps(&self) -> &[Step] {
        &self.steps
    }

    /// The value of the last step whose time is <= `t`; the first value before the first time.
    pub fn value_at(&self, t: f64) -> f64 {
        if t.is_nan() {
            return f64::NAN;
        }
        let after = self.steps.partition_point(|s| s.time <= t);
        let step = after.checked_sub(1).and_then(|i| self.steps.get(i));
        step.or(self.steps.first()).map_or(f64::NAN, |s| s.value)
    }

    /// `value_at` of each time.
    pub fn sample(&self, times: &[f64]) -> Vec<f64> {
        times.iter().map(|&t| self.value_at(t)).collect()
    }
}

fn parse_item(index: usize, item: &str) -> Result<Step, ScheduleError> {
    let Some((value, time)) = item.split_once('@') else {
        return Err(ScheduleError::MissingAt {
            index,
            item: item.into(),
        });
    };
    let number = |part: &'static str, text: &str| {
        text.trim()
            .parse::<f64>()
            .map_err(|_| ScheduleError::NonNumeric {
                index,
                item: item.into(),
                part,
                text: text.trim().into(),
            })
    };
    Ok(Step {
        value: number("value", value)?,
        time: number("time", time)?,
    })
}

impl fmt::Display for ReferenceSchedule {
    /// The `value@time,...` syntax; numbers in shortest round-trip form.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, s) in self.steps.iter().enumerate() {
            let sep = if i == 0 { "" } else { "," };
            write!(f, "{sep}{}@{}", number(s.value), number(s.time))?;
        }
        Ok(())
    }
}

impl FromStr for ReferenceSchedule {
    type Err = ScheduleError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ReferenceSchedule::parse(s)
    }
}

impl Serialize for ReferenceSchedule {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for ReferenceSchedule {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        ReferenceSchedule::parse(&text).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lab() -> ReferenceSchedule {
        ReferenceSchedule::parse("0@0,1@5,1.5@15").expect("valid")
    }

    #[test]
    fn the_lab_schedule_holds_each_value_until_the_next_time() {
        let s = lab();
        assert_eq!(s.steps().len(), 3);
        assert_eq!(
            s.sample(&[-1.0, 0.0, 4.99, 5.0, 14.9, 15.0, 99.0]),
            vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.5, 1.5]
        );
        assert!(s.value_at(f64::NAN).is_nan());
    }

    #[test]
    fn before_the_first_time_the_first_value_holds() {
        let s = ReferenceSchedule::parse("2@1").expect("valid");
        assert_eq!(s.value_at(0.0), 2.0);
    }

    #[test]
    fn display_prints_the_same_syntax_back() {
        assert_eq!(lab().to_string(), "0@0,1@5,1.5@15");
        let spaced = ReferenceSchedule::parse(" 0 @ 0 , -0.25@1e1 ").expect("valid");
        assert_eq!(spaced.to_string(), "0@0,-0.25@10");
        assert_eq!(
            ReferenceSchedule::parse(&spaced.to_string()).ok(),
            Some(spaced)
        );
    }

    #[test]
    fn each_bad_item_is_named() {
        let err = |t: &str| ReferenceSchedule::parse(t).expect_err(t);
        assert_eq!(err(""), ScheduleError::Empty);
        assert_eq!(
            err("0@0,1"),
            ScheduleError::MissingAt {
                index: 2,
                item: "1".into()
            }
        );
        assert!(matches!(
            err("0@0,,1@2"),
            ScheduleError::MissingAt { index: 2, .. }
        ));
        assert!(matches!(
            err("0@0,x@5"),
            ScheduleError::NonNumeric {
                index: 2,
                part: "value",
                ..
            }
        ));
        assert!(matches!(
            err("0@0,1@5@6"),
            ScheduleError::NonNumeric { part: "time", .. }
        ));
        assert!(matches!(
            err("0@0,1@inf"),
            ScheduleError::NonFinite {
                index: 2,
                part: "time",
                ..
            }
        ));
        let e = err("0@0,1@5,2@5");
        assert!(
            matches!(e, ScheduleError::NotIncreasing { index: 3, .. }),
            "{e:?}"
        );
        assert_eq!(
            e.to_string(),
            "item 3 '2@5': time 5 does not come after the previous time 5"
        );
        assert_eq!(e.code(), "schedule_not_increasing");
    }

    #[test]
    fn serde_uses_the_text_form() {
        let json = serde_json::to_string(&lab()).expect("serialise");
        assert_eq!(json, "\"0@0,1@5,1.5@15\"");
        let back: ReferenceSchedule = serde_json::from_str(&json).expect("deserialise");
        assert_eq!(back, lab());
        assert!(serde_json::from_str::<ReferenceSchedule>("\"1@2,0@1\"").is_err());
    }
}
