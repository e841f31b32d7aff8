//! Reading a stored result back exactly: JSON has no NaN or infinity, so serde_json writes a
//! non-finite number as `null` (an interval that could not be computed, the fit % of a
//! structure that failed). [`from_json`] reads such a `null` where a number is expected as NaN
//! again, and everything else as serde_json does.

use serde::de::{self, DeserializeOwned, Deserializer, IntoDeserializer, Visitor};
use serde_json::Value;

/// Parses `text` into `T`, a `null` in an `f64` field read as NaN.
pub fn from_json<T: DeserializeOwned>(text: &str) -> Result<T, serde_json::Error> {
    let value: Value = serde_json::from_str(text)?;
    T::deserialize(Lenient(&value))
}

struct Lenient<'a>(&'a Value);

type Error = serde_json::Error;

impl<'de, 'a> Deserializer<'de> for Lenient<'a> {
    type Error = Error;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
        match self.0 {
            Value::Null => visitor.visit_unit(),
            Value::Bool(b) => visitor.visit_bool(*b),
            Value::Number(n) => match (n.as_u64(), n.as_i64(), n.as_f64()) {
                (Some(u), _, _) => visitor.visit_u64(u),
                (None, Some(i), _) => visitor.visit_i64(i),
                (None, None, Some(x)) => visitor.visit_f64(x),
                _ => Err(de::Error::custom(format!("unreadable number {n}"))),
            },
            Value::String(s) => visitor.visit_str(s),
            Value::Array(items) => visitor.visit_seq(Seq(items.iter())),
            Value::Object(map) => visitor.visit_map(Entries {
                iter: map.iter(),
                value: None,
            }),
        }
    }

    fn deserialize_f64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
        match self.0 {
            Value::Null => visitor.visit_f64(f64::NAN),
            _ => self.deserialize_any(visitor),
        }
    }

    fn deserialize_f32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
        self.deserialize_f64(visitor)
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
        match self.0 {
            Value::Null => visitor.visit_none(),
            _ => visitor.visit_some(self),
        }
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, Error> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, Error> {
        match self.0 {
            // The results' enums are all written as strings (unit variants).
            Value::String(s) => visitor.visit_enum(s.as_str().into_deserializer()),
            other => Err(de::Error::custom(format!(
                "expected a string naming a variant, got {other}"
            ))),
        }
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 char str string bytes byte_buf unit
        unit_struct seq tuple tuple_struct map struct identifier ignored_any
    }
}

struct Seq<'a>(std::slice::Iter<'a, Value>);

impl<'de, 'a> de::SeqAccess<'de> for Seq<'a> {
    type Error = Error;
    fn next_element_seed<T: de::DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, Error> {
        self.0
            .next()
            .map(|v| seed.deserialize(Lenient(v)))
            .transpose()
    }
}

struct Entries<'a> {
    iter: serde_json::map::Iter<'a>,
    value: Option<&'a Value>,
}

impl<'de, 'a> de::MapAccess<'de> for Entries<'a> {
    type Error = Error;
    fn next_key_seed<K: de::DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, Error> {
        let Some((k, v)) = self.iter.next() else {
            return Ok(None);
        };
        self.value = Some(v);
        let key: de::value::StrDeserializer<'_, Error> = k.as_str().into_deserializer();
        seed.deserialize(key).map(Some)
    }

    fn next_value_seed<V: de::DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, Error> {
        let v = self
            .value
            .take()
            .ok_or_else(|| de::Error::custom("a map value without its key"))?;
        seed.deserialize(Lenient(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::{Deserialize, Serialize};

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    enum Mode {
        Fast,
        Exact,
    }

    #[derive(Debug, Serialize, Deserialize)]
    struct Row {
        x: f64,
        pair: [f64; 2],
        list: Vec<f64>,
        maybe: Option<f64>,
        n: usize,
        mode: Mode,
        name: String,
        nested: Vec<Inner>,
    }

    #[derive(Debug, Serialize, Deserialize)]
    struct Inner {
        y: f64,
    }

    #[test]
    fn nan_written_as_null_reads_back_as_nan_and_the_rest_exactly() {
        let row = Row {
            x: f64::NAN,
            pair: [f64::NEG_INFINITY, 0.1 + 0.2],
            list: vec![1e-300, f64::NAN],
            maybe: None,
            n: 7,
            mode: Mode::Exact,
            name: "h0[0]".into(),
            nested: vec![Inner { y: f64::NAN }, Inner { y: -2.5 }],
        };
        let text = serde_json::to_string(&row).expect("serialises");
        assert!(
            serde_json::from_str::<Row>(&text).is_err(),
            "plain serde refuses null"
        );
        let back: Row = from_json(&text).expect("reads");
        assert!(back.x.is_nan() && back.pair[0].is_nan() && back.list[1].is_nan());
        assert_eq!(back.pair[1], 0.1 + 0.2);
        assert_eq!(back.list[0], 1e-300);
        assert_eq!((back.maybe, back.n, back.mode), (None, 7, Mode::Exact));
        assert_eq!(back.name, "h0[0]");
        assert!(back.nested[0].y.is_nan() && back.nested[1].y == -2.5);
        assert!(
            from_json::<Row>("{\"x\": 1}").is_err(),
            "missing fields are still errors"
        );
    }
}
