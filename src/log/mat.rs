//! Parses MAT-file v5 bytes (as MATLAB and Simulink write them) into named MATLAB values.
//!
//! Layout: a 128-byte header (116 bytes of text starting `MATLAB 5.0 MAT-file`, 8 bytes of
//! subsystem offset, version 0x0100, endian indicator `IM` little / `MI` big endian; both are
//! read), then data elements. Each element has an 8-byte tag (type, byte count) and data
//! padded to 8 bytes, or the 4-byte "small" tag (byte count in the upper 16 bits, at most 4
//! data bytes in the same 8 bytes). Top-level elements are miMATRIX (14), or miCOMPRESSED
//! (15: an unpadded zlib stream of miMATRIX elements). A miMATRIX holds array flags (class in
//! the low byte), dimensions, a name, then per class: numeric data of any MAT numeric type
//! (converted to `f64`; column-major), struct field names and one miMATRIX per field and
//! element, cell items, or (skipped) char data. Sparse, object, complex and other arrays
//! are kept as [`Value::Unsupported`] so that the file still reads if they are not needed.
//! Any malformed byte is an error naming the file, a byte offset and what is wrong.

use super::mat_element::*;
use super::LogError;
use miniz_oxide::inflate::decompress_to_vec_zlib_with_limit;
use std::cell::Cell;

const HEADER_LEN: usize = 128;
/// Deeper nesting than Simulink ever writes is taken as corrupt (and bounds the recursion).
const MAX_DEPTH: usize = 32;
/// Compressed elements inflating beyond this in all are refused (a zlib bomb, not a flight log:
/// the kit's logs inflate to tens of kilobytes). An element whose tag declares more is refused
/// before it is inflated.
const MAX_INFLATED: usize = 32 << 20;
/// The most numbers a file may decode to (32 MiB as `f64`), checked against each array's
/// declared dimensions before its data is converted; every array node costs
/// [`NODE_COST`] of it too, so a file of millions of empty cells is refused as well.
const MAX_VALUES: usize = 4 << 20;
const NODE_COST: usize = 8;

/// What the rest of a file may still take: inflated bytes and decoded values.
struct Budget {
    inflated: usize,
    values: Cell<usize>,
}

impl Budget {
    fn new() -> Budget {
        Budget {
            inflated: MAX_INFLATED,
            values: Cell::new(MAX_VALUES),
        }
    }

    /// Takes `n` values for `what` at byte `at`, or refuses naming the limit.
    fn take(&self, n: usize, at: usize, what: &str) -> Result<(), Bad> {
        let left = self.values.get();
        if n > left {
            let msg = format!(
                "{what}: {n} values would pass the limit of {MAX_VALUES} decoded values per file"
            );
            return Err(Bad::new(at, msg));
        }
        self.values.set(left - n);
        Ok(())
    }
}

const MX_CELL: u32 = 1;
const MX_STRUCT: u32 = 2;
const MX_OBJECT: u32 = 3;
const MX_CHAR: u32 = 4;
const MX_SPARSE: u32 = 5;
/// mxDOUBLE_CLASS (6), mxSINGLE (7), int8 .. uint64 (8 ..= 15).
const MX_NUMERIC: std::ops::RangeInclusive<u32> = 6..=15;

/// One top-level variable of a MAT file.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// The MATLAB variable name.
    pub name: String,
    /// Its array.
    pub value: Value,
}

/// A MATLAB array, as far as flight logs need it.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// Real numeric (or logical) array; `data` is column-major, `dims` has at least 2 entries.
    Numeric { dims: Vec<usize>, data: Vec<f64> },
    /// Struct array: `elements[i][j]` is field `fields[j]` of element `i` (column-major).
    Struct {
        dims: Vec<usize>,
        fields: Vec<String>,
        elements: Vec<Vec<Value>>,
    },
    /// Cell array, items column-major.
    Cell { dims: Vec<usize>, items: Vec<Value> },
    /// Character array (text not decoded: logs do not need it).
    Char { dims: Vec<usize> },
    /// An array this reader does not decode (sparse, object, complex, unknown class).
    Unsupported { what: String },
}

impl Value {
    /// Field `name` of a 1x1 struct.
    pub fn field(&self, name: &str) -> Option<&Value> {
        match self {
            Value::Struct {
                fields, elements, ..
            } => {
                let j = fields.iter().position(|f| f == name)?;
                elements.first()?.get(j)
            }
            _ => None,
        }
    }
}

/// Reads every variable of a MAT v5 file.
pub fn parse(file: &str, bytes: &[u8]) -> Result<Vec<Variable>, LogError> {
    let order = header(bytes).map_err(|b| b.at_file(file))?;
    let mut top = Reader::new(bytes, HEADER_LEN, bytes.len(), order);
    let mut vars = Vec::new();
    // One budget for the whole file, so many small elements cannot add up to more memory
    // than one large one may take.
    let mut budget = Budget::new();
    while let Some(el) = top.next_element().map_err(|b| b.at_file(file))? {
        match el.ty {
            MI_MATRIX => {
                let var = variable(bytes, &el, order, &budget).map_err(|b| b.at_file(file))?;
                vars.push(var);
            }
            MI_COMPRESSED => vars.extend(compressed(file, &el, order, &mut budget)?),
            // Zero bytes between elements: padding some writers leave after compressed data.
            0 if el.data.is_empty() => {}
            ty => {
                let msg = format!(
                    "top-level element of type {ty}, expected miMATRIX (14) or miCOMPRESSED (15)"
                );
                return Err(Bad::new(el.at, msg).at_file(file));
            }
        }
    }
    Ok(vars)
}

/// Checks the 128-byte header; returns the byte order it declares.
fn header(bytes: &[u8]) -> Result<Order, Bad> {
    if bytes.starts_with(b"MATLAB 7.3 MAT-file") {
        return Err(Bad::new(
            0,
            "MAT v7.3 (HDF5) files are not supported: save with -v7",
        ));
    }
    if !bytes.starts_with(b"MATLAB 5.0 MAT-file") {
        return Err(Bad::new(
            0,
            "not a MAT v5 file: the header does not start with 'MATLAB 5.0 MAT-file'",
        ));
    }
    let (Some(version), Some(endian)) = (bytes.get(124..126), bytes.get(126..128)) else {
        let msg = format!("truncated header: {} of its 128 bytes", bytes.len());
        return Err(Bad::new(bytes.len(), msg));
    };
    let order = match endian {
        b"IM" => Order::Little,
        b"MI" => Order::Big,
        other => {
            let msg = format!("endian indicator {other:?}, expected \"IM\" or \"MI\"");
            return Err(Bad::new(126, msg));
        }
    };
    let v = [version[0], version[1]];
    let version = match order {
        Order::Little => u16::from_le_bytes(v),
        Order::Big => u16::from_be_bytes(v),
    };
    if version != 0x0100 {
        return Err(Bad::new(
            124,
            format!("version 0x{version:04x}, expected 0x0100"),
        ));
    }
    Ok(order)
}

/// The variables of a miCOMPRESSED element (errors located inside the inflated data).
fn compressed(
    file: &str,
    el: &Element,
    order: Order,
    budget: &mut Budget,
) -> Result<Vec<Variable>, LogError> {
    let fail = |e: String| {
        let msg = format!(
            "compressed element of {} bytes does not inflate: {e}",
            el.data.len()
        );
        Bad::new(el.at, msg).at_file(file)
    };
    let declared = declared_inflated_size(el.data, order).map_err(fail)?;
    if declared > budget.inflated {
        let msg = format!(
            "compressed element declares {declared} bytes, more than the {} left of the limit of {MAX_INFLATED} inflated bytes per file",
            budget.inflated
        );
        return Err(Bad::new(el.at, msg).at_file(file));
    }
    // Inflated incrementally up to the limit: a stream that inflates past what it declared
    // stops there.
    let inflated = decompress_to_vec_zlib_with_limit(el.data, budget.inflated)
        .map_err(|e| fail(e.to_string()))?;
    budget.inflated -= inflated.len();
    let mut r = Reader::new(&inflated, 0, inflated.len(), order);
    let mut vars = Vec::new();
    while let Some(inner) = r.next_element().map_err(|b| b.inside(file, el.at))? {
        if inner.ty != MI_MATRIX {
            let msg = format!("element of type {}, expected miMATRIX (14)", inner.ty);
            return Err(Bad::new(inner.at, msg).inside(file, el.at));
        }
        let var = variable(&inflated, &inner, order, budget).map_err(|b| b.inside(file, el.at))?;
        vars.push(var);
    }
    Ok(vars)
}

/// The bytes the first element inside a compressed stream says it takes (its tag and data),
/// read by inflating just its 8-byte tag.
fn declared_inflated_size(data: &[u8], order: Order) -> Result<usize, String> {
    let tag = match decompress_to_vec_zlib_with_limit(data, 8) {
        Ok(all) => all,
        Err(e) if e.status == miniz_oxide::inflate::TINFLStatus::HasMoreOutput => e.output,
        Err(e) => return Err(e.to_string()),
    };
    let r = Reader::new(&tag, 0, tag.len(), order);
    match (r.u32_at(0), r.u32_at(4)) {
        // A small-format tag holds its data in the same 8 bytes.
        (Some(word), Some(n)) if word >> 16 == 0 => Ok((n as usize).saturating_add(8)),
        _ => Ok(tag.len()),
    }
}

fn variable(buf: &[u8], el: &Element, order: Order, budget: &Budget) -> Result<Variable, Bad> {
    let (name, value) = matrix(buf, el, order, 0, budget)?;
    Ok(Variable { name, value })
}

/// A miMATRIX element's name and value.
fn matrix(
    buf: &[u8],
    el: &Element,
    order: Order,
    depth: usize,
    budget: &Budget,
) -> Result<(String, Value), Bad> {
    budget.take(NODE_COST, el.at, "array")?;
    if depth > MAX_DEPTH {
        return Err(Bad::new(
            el.at,
            format!("arrays nested deeper than {MAX_DEPTH} levels"),
        ));
    }
    if el.data.is_empty() {
        // MATLAB writes an empty struct field as a miMATRIX of no bytes.
        return Ok((
            String::new(),
            Value::Numeric {
                dims: vec![0, 0],
                data: vec![],
            },
        ));
    }
    let mut r = Reader::new(buf, el.data_at, el.data_at + el.data.len(), order);
    let flags = r.expect(&[MI_UINT32], "array flags")?;
    let word = Reader::new(flags.data, 0, flags.data.len(), order).u32_at(0);
    let word = word.ok_or_else(|| Bad::new(flags.at, "array flags shorter than 4 bytes"))?;
    let (class, complex) = (word & 0xff, word & 0x0800 != 0);
    let known = MX_NUMERIC.contains(&class) || (MX_CELL..=MX_SPARSE).contains(&class);
    if !known {
        return Ok((
            String::new(),
            Value::Unsupported {
                what: format!("array class {class}"),
            },
        ));
    }
    let dims = dims(&r.expect(&[MI_INT32], "dimensions")?, order)?;
    let name_el = r.expect(&[MI_INT8, MI_UINT8], "array name")?;
    let name = text(name_el.data);
    let value = match class {
        MX_STRUCT => structure(&mut r, dims, depth, budget)?,
        MX_CELL => cell(&mut r, dims, depth, budget)?,
        MX_CHAR => {
            r.next_element()?;
            Value::Char { dims }
        }
        MX_SPARSE => Value::Unsupported {
            what: "sparse array".into(),
        },
        MX_OBJECT => Value::Unsupported {
            what: "object".into(),
        },
        _ => numeric(&mut r, dims, complex, budget)?,
    };
    Ok((name, value))
}

fn dims(el: &Element, order: Order) -> Result<Vec<usize>, Bad> {
    let raw = decode(MI_INT32, el.data, order).map_err(|m| Bad::new(el.at, m))?;
    if raw.len() < 2 || raw.iter().any(|&d| d < 0.0) {
        return Err(Bad::new(
            el.at,
            format!("dimensions {raw:?}: need 2 or more, none negative"),
        ));
    }
    Ok(raw.iter().map(|&d| d as usize).collect())
}

fn count(dims: &[usize], at: usize) -> Result<usize, Bad> {
    dims.iter()
        .try_fold(1usize, |acc, &d| acc.checked_mul(d))
        .ok_or_else(|| Bad::new(at, format!("dimensions {dims:?} overflow")))
}

/// The bytes one value of numeric MAT type `ty` takes.
fn value_size(ty: u32) -> usize {
    match ty {
        MI_INT8 | MI_UINT8 => 1,
        MI_INT16 | MI_UINT16 => 2,
        MI_INT32 | MI_UINT32 | MI_SINGLE => 4,
        _ => 8,
    }
}

/// Numeric data, its declared size checked against the data and the budget before any of it
/// is converted.
fn numeric(r: &mut Reader, dims: Vec<usize>, complex: bool, budget: &Budget) -> Result<Value, Bad> {
    let n = count(&dims, r.pos)?;
    budget.take(n, r.pos, &format!("dimensions {dims:?}"))?;
    let real = r.expect(
        &[
            MI_INT8, MI_UINT8, MI_INT16, MI_UINT16, MI_INT32, MI_UINT32, MI_SINGLE, MI_DOUBLE,
            MI_INT64, MI_UINT64,
        ],
        "numeric data",
    )?;
    let size = value_size(real.ty);
    if real.data.len() % size == 0 && real.data.len() / size != n {
        let msg = format!(
            "dimension mismatch: dimensions {dims:?} make {n} values, the data holds {}",
            real.data.len() / size
        );
        return Err(Bad::new(real.at, msg));
    }
    let data = decode(real.ty, real.data, r.order).map_err(|m| Bad::new(real.at, m))?;
    if complex {
        r.next_element()?;
        return Ok(Value::Unsupported {
            what: "complex array".into(),
        });
    }
    Ok(Value::Numeric { dims, data })
}

fn structure(
    r: &mut Reader,
    dims: Vec<usize>,
    depth: usize,
    budget: &Budget,
) -> Result<Value, Bad> {
    let len_el = r.expect(&[MI_INT32], "field name length")?;
    let len = decode(MI_INT32, len_el.data, r.order).map_err(|m| Bad::new(len_el.at, m))?;
    let len = match len.first() {
        Some(&l) if l >= 1.0 => l as usize,
        _ => {
            return Err(Bad::new(
                len_el.at,
                format!("field name length {len:?}, expected a positive number"),
            ))
        }
    };
    let names_el = r.expect(&[MI_INT8, MI_UINT8], "field names")?;
    if names_el.data.len() % len != 0 {
        let msg = format!(
            "{} bytes of field names are not a multiple of the name length {len}",
            names_el.data.len()
        );
        return Err(Bad::new(names_el.at, msg));
    }
    let fields: Vec<String> = names_el.data.chunks(len).map(text).collect();
    let n = count(&dims, r.pos)?;
    let mut elements = Vec::new();
    // With no fields nothing follows; do not loop over a (possibly huge) element count.
    for _ in 0..if fields.is_empty() { 0 } else { n } {
        let mut values = Vec::with_capacity(fields.len());
        for f in &fields {
            let el = r.expect(&[MI_MATRIX], &format!("struct field '{f}'"))?;
            values.push(matrix(r.buf, &el, r.order, depth + 1, budget)?.1);
        }
        elements.push(values);
    }
    Ok(Value::Struct {
        dims,
        fields,
        elements,
    })
}

fn cell(r: &mut Reader, dims: Vec<usize>, depth: usize, budget: &Budget) -> Result<Value, Bad> {
    let n = count(&dims, r.pos)?;
    let mut items = Vec::new();
    for _ in 0..n {
        let el = r.expect(&[MI_MATRIX], "cell item")?;
        items.push(matrix(r.buf, &el, r.order, depth + 1, budget)?.1);
    }
    Ok(Value::Cell { dims, items })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header_bytes(endian: &[u8; 2], version: [u8; 2]) -> Vec<u8> {
        let mut h = b"MATLAB 5.0 MAT-file, test".to_vec();
        h.resize(124, b' ');
        h.extend(version);
        h.extend(endian);
        h
    }

    fn message(r: Result<Vec<Variable>, LogError>) -> (u64, String) {
        match r {
            Err(LogError::Mat {
                offset, message, ..
            }) => (offset, message),
            other => panic!("expected a MAT error, got {other:?}"),
        }
    }

    #[test]
    fn a_header_only_file_has_no_variables() {
        assert_eq!(
            parse("h.mat", &header_bytes(b"IM", [0, 1])).ok(),
            Some(vec![])
        );
        assert_eq!(
            parse("h.mat", &header_bytes(b"MI", [1, 0])).ok(),
            Some(vec![])
        );
    }

    #[test]
    fn bad_headers_are_named_with_their_offset() {
        assert_eq!(message(parse("h", &header_bytes(b"XX", [0, 1]))).0, 126);
        assert_eq!(message(parse("h", &header_bytes(b"IM", [0, 2]))).0, 124);
        assert!(message(parse("h", b"MATLAB 5.0 MAT-file"))
            .1
            .contains("truncated header"));
        assert!(message(parse("h", b"MATLAB 7.3 MAT-file"))
            .1
            .contains("HDF5"));
        assert!(message(parse("h", b"t,h\n"))
            .1
            .contains("not a MAT v5 file"));
    }

    #[test]
    fn a_truncated_element_names_its_offset_and_size() {
        let mut b = header_bytes(b"IM", [0, 1]);
        b.extend(14u32.to_le_bytes());
        b.extend(64u32.to_le_bytes());
        b.extend([0u8; 10]);
        let (offset, msg) = message(parse("t.mat", &b));
        assert_eq!(offset, 128);
        assert!(
            msg.contains("truncated element") && msg.contains("64"),
            "{msg}"
        );
    }
}
