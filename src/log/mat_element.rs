//! The byte level of MAT v5: element tags (normal and small format), padding and numeric data.

use super::LogError;

pub(super) const MI_INT8: u32 = 1;
pub(super) const MI_UINT8: u32 = 2;
pub(super) const MI_INT16: u32 = 3;
pub(super) const MI_UINT16: u32 = 4;
pub(super) const MI_INT32: u32 = 5;
pub(super) const MI_UINT32: u32 = 6;
pub(super) const MI_SINGLE: u32 = 7;
pub(super) const MI_DOUBLE: u32 = 9;
pub(super) const MI_INT64: u32 = 12;
pub(super) const MI_UINT64: u32 = 13;
pub(super) const MI_MATRIX: u32 = 14;
pub(super) const MI_COMPRESSED: u32 = 15;

/// A problem at byte `at` of the stream being read (the file, or inflated data).
pub(super) struct Bad {
    pub(super) at: usize,
    pub(super) msg: String,
}

impl Bad {
    pub(super) fn new(at: usize, msg: impl Into<String>) -> Bad {
        Bad {
            at,
            msg: msg.into(),
        }
    }

    /// For bytes of the file itself.
    pub(super) fn at_file(self, file: &str) -> LogError {
        LogError::Mat {
            file: file.into(),
            offset: self.at as u64,
            message: self.msg,
        }
    }

    /// For data inflated from the compressed element at file offset `element`.
    pub(super) fn inside(self, file: &str, element: usize) -> LogError {
        LogError::Mat {
            file: file.into(),
            offset: element as u64,
            message: format!(
                "{} (at byte {} of the data inflated from the compressed element)",
                self.msg, self.at
            ),
        }
    }
}

/// Byte order, from the header's endian indicator.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Order {
    Little,
    Big,
}

/// A data element: its type, the offset of its tag and its data.
pub(super) struct Element<'a> {
    pub(super) ty: u32,
    pub(super) at: usize,
    pub(super) data: &'a [u8],
    pub(super) data_at: usize,
}

/// Reads elements from `buf[pos..end]`; offsets stay those of `buf` for the messages.
pub(super) struct Reader<'a> {
    pub(super) buf: &'a [u8],
    pub(super) pos: usize,
    pub(super) end: usize,
    pub(super) order: Order,
}

impl<'a> Reader<'a> {
    pub(super) fn new(buf: &'a [u8], pos: usize, end: usize, order: Order) -> Reader<'a> {
        Reader {
            buf,
            pos,
            end: end.min(buf.len()),
            order,
        }
    }

    pub(super) fn u32_at(&self, at: usize) -> Option<u32> {
        let b = self.buf.get(at..at.checked_add(4)?.min(self.end))?;
        let b: [u8; 4] = b.try_into().ok()?;
        Some(match self.order {
            Order::Little => u32::from_le_bytes(b),
            Order::Big => u32::from_be_bytes(b),
        })
    }

    /// The next element, or `None` at the end; a tag or data running past the end is an error.
    pub(super) fn next_element(&mut self) -> Result<Option<Element<'a>>, Bad> {
        let at = self.pos;
        if at >= self.end {
            return Ok(None);
        }
        let remain = self.end - at;
        let truncated = |what: String| {
            Bad::new(
                at,
                format!("truncated element: {what}, {remain} bytes remain"),
            )
        };
        let word = self
            .u32_at(at)
            .ok_or_else(|| truncated("no room for a tag".into()))?;
        let (ty, n, data_at, step) = if word >> 16 != 0 {
            let n = (word >> 16) as usize;
            if n > 4 {
                return Err(Bad::new(
                    at,
                    format!("small data element declares {n} bytes, at most 4 fit"),
                ));
            }
            (word & 0xffff, n, at + 4, 8)
        } else {
            let n = self
                .u32_at(at + 4)
                .ok_or_else(|| truncated("no room for an 8-byte tag".into()))?;
            let n = n as usize;
            // Compressed elements are not padded; every other element is, to 8 bytes.
            let padded = if word == MI_COMPRESSED {
                n
            } else {
                n.div_ceil(8) * 8
            };
            (word, n, at + 8, padded.saturating_add(8))
        };
        let data = data_at
            .checked_add(n)
            .filter(|&e| e <= self.end)
            .and_then(|e| self.buf.get(data_at..e))
            .ok_or_else(|| truncated(format!("type {ty} declares {n} data bytes")))?;
        self.pos = at.saturating_add(step).min(self.end);
        Ok(Some(Element {
            ty,
            at,
            data,
            data_at,
        }))
    }

    /// The next element, which must exist and be of one of the `types`.
    pub(super) fn expect(&mut self, types: &[u32], what: &str) -> Result<Element<'a>, Bad> {
        let at = self.pos;
        match self.next_element()? {
            Some(el) if types.contains(&el.ty) => Ok(el),
            Some(el) => Err(Bad::new(
                el.at,
                format!("{what}: element type {}, expected {types:?}", el.ty),
            )),
            None => Err(Bad::new(at, format!("{what} missing: the array ends here"))),
        }
    }
}

/// Text up to the first NUL (names are ASCII; anything else is kept lossily).
pub(super) fn text(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(bytes.get(..end).unwrap_or_default()).into_owned()
}

/// Numeric data of MAT type `ty` as `f64` (64-bit integers round to the nearest `f64`).
pub(super) fn decode(ty: u32, data: &[u8], order: Order) -> Result<Vec<f64>, String> {
    macro_rules! each {
        ($t:ty) => {
            chunks(data, |b| match order {
                Order::Little => <$t>::from_le_bytes(b) as f64,
                Order::Big => <$t>::from_be_bytes(b) as f64,
            })
        };
    }
    match ty {
        MI_INT8 => Ok(data.iter().map(|&b| b as i8 as f64).collect()),
        MI_UINT8 => Ok(data.iter().map(|&b| b as f64).collect()),
        MI_INT16 => each!(i16),
        MI_UINT16 => each!(u16),
        MI_INT32 => each!(i32),
        MI_UINT32 => each!(u32),
        MI_SINGLE => each!(f32),
        MI_DOUBLE => each!(f64),
        MI_INT64 => each!(i64),
        MI_UINT64 => each!(u64),
        other => Err(format!("data type {other} is not numeric")),
    }
}

pub(super) fn chunks<const N: usize>(
    data: &[u8],
    f: impl Fn([u8; N]) -> f64,
) -> Result<Vec<f64>, String> {
    if data.len() % N != 0 {
        return Err(format!(
            "{} data bytes are not a whole number of {N}-byte values",
            data.len()
        ));
    }
    Ok(data
        .chunks_exact(N)
        .map(|c| f(<[u8; N]>::try_from(c).unwrap_or([0; N])))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    pub(super) fn every_numeric_type_decodes_in_both_byte_orders() {
        let le = |v: &[u8]| decode(MI_INT16, v, Order::Little);
        assert_eq!(le(&[0xff, 0xff, 2, 0]).ok(), Some(vec![-1.0, 2.0]));
        assert_eq!(decode(MI_INT16, &[0, 2], Order::Big).ok(), Some(vec![2.0]));
        assert_eq!(
            decode(MI_INT8, &[0xfe], Order::Little).ok(),
            Some(vec![-2.0])
        );
        assert_eq!(
            decode(MI_UINT8, &[0xfe], Order::Little).ok(),
            Some(vec![254.0])
        );
        let d = 1.5f64.to_be_bytes();
        assert_eq!(decode(MI_DOUBLE, &d, Order::Big).ok(), Some(vec![1.5]));
        let s = (-0.25f32).to_le_bytes();
        assert_eq!(decode(MI_SINGLE, &s, Order::Little).ok(), Some(vec![-0.25]));
        let u = u64::MAX.to_le_bytes();
        assert_eq!(
            decode(MI_UINT64, &u, Order::Little).ok(),
            Some(vec![u64::MAX as f64])
        );
        assert!(decode(MI_INT32, &[1, 2, 3], Order::Little).is_err());
        assert!(decode(16, &[1], Order::Little).is_err());
    }
}
