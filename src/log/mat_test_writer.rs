//! Test-only MAT v5 writer (both byte orders, optionally compressed) and the tests that use it.

use crate::log::{FlightLog, LogError};

/// An array to write. Numeric data is stored as MAT type `ty` under array class `class`.
pub(crate) enum Arr {
    Num {
        class: u32,
        ty: u32,
        dims: Vec<usize>,
        data: Vec<f64>,
    },
    Char(String),
    Struct(Vec<(String, Arr)>),
    StructArray(Vec<String>, Vec<Vec<Arr>>),
    Cell(Vec<Arr>),
    /// Array flags, dimensions and name of an array of `class`, then nothing.
    Bare(u32),
}

pub(crate) fn double(rows: usize, cols: usize, data: &[f64]) -> Arr {
    Arr::Num {
        class: 6,
        ty: 9,
        dims: vec![rows, cols],
        data: data.to_vec(),
    }
}

/// A Simulink Structure With Time, as the To Workspace block writes it.
pub(crate) fn with_time(time: &[f64], values: Arr) -> Arr {
    let n = time.len();
    let signals = Arr::Struct(vec![
        ("values".into(), values),
        (
            "dimensions".into(),
            Arr::Num {
                class: 6,
                ty: 2,
                dims: vec![1, 1],
                data: vec![2.0],
            },
        ),
        ("label".into(), Arr::Char(String::new())),
    ]);
    Arr::Struct(vec![
        ("time".into(), double(n, 1, time)),
        ("signals".into(), signals),
        ("blockName".into(), Arr::Char("Model/To Workspace".into())),
    ])
}

pub(crate) struct Writer {
    pub big: bool,
    pub compress: bool,
}

impl Writer {
    pub(crate) fn file(&self, vars: &[(&str, Arr)]) -> Vec<u8> {
        let mut out = b"MATLAB 5.0 MAT-file, Platform: test, Created by: quadid tests".to_vec();
        out.resize(116, b' ');
        out.extend([0u8; 8]);
        out.extend(self.u16(0x0100));
        out.extend(if self.big { b"MI" } else { b"IM" });
        for (name, arr) in vars {
            let m = self.matrix(name, arr);
            if self.compress {
                let z = miniz_oxide::deflate::compress_to_vec_zlib(&m, 6);
                out.extend(self.u32(15));
                out.extend(self.u32(z.len() as u32));
                out.extend(z);
            } else {
                out.extend(m);
            }
        }
        out
    }

    fn u16(&self, x: u16) -> [u8; 2] {
        if self.big {
            x.to_be_bytes()
        } else {
            x.to_le_bytes()
        }
    }

    fn u32(&self, x: u32) -> [u8; 4] {
        if self.big {
            x.to_be_bytes()
        } else {
            x.to_le_bytes()
        }
    }

    /// A data element; up to 4 bytes go in the small format, as MATLAB writes them.
    fn element(&self, out: &mut Vec<u8>, ty: u32, data: &[u8]) {
        if !data.is_empty() && data.len() <= 4 {
            out.extend(self.u32(((data.len() as u32) << 16) | ty));
            out.extend(data);
            out.resize(out.len() + 4 - data.len(), 0);
        } else {
            out.extend(self.u32(ty));
            out.extend(self.u32(data.len() as u32));
            out.extend(data);
            out.resize(out.len() + (8 - data.len() % 8) % 8, 0);
        }
    }

    fn matrix(&self, name: &str, arr: &Arr) -> Vec<u8> {
        let mut body = Vec::new();
        let (class, dims) = match arr {
            Arr::Num { class, dims, .. } => (*class, dims.clone()),
            Arr::Char(s) => (4, vec![usize::from(!s.is_empty()), s.len()]),
            Arr::Struct(_) => (2, vec![1, 1]),
            Arr::StructArray(_, e) => (2, vec![1, e.len()]),
            Arr::Cell(items) => (1, vec![1, items.len()]),
            Arr::Bare(class) => (*class, vec![1, 1]),
        };
        let flags: Vec<u8> = [self.u32(class), self.u32(0)].concat();
        self.element(&mut body, 6, &flags);
        let dims: Vec<u8> = dims.iter().flat_map(|&d| self.u32(d as u32)).collect();
        self.element(&mut body, 5, &dims);
        self.element(&mut body, 1, name.as_bytes());
        match arr {
            Arr::Num { ty, data, .. } => self.element(&mut body, *ty, &self.encode(*ty, data)),
            Arr::Char(s) => self.element(&mut body, 16, s.as_bytes()),
            Arr::Struct(fields) => {
                let names: Vec<String> = fields.iter().map(|(n, _)| n.clone()).collect();
                let values: Vec<&Arr> = fields.iter().map(|(_, a)| a).collect();
                self.fields(&mut body, &names, &[values]);
            }
            Arr::StructArray(names, elements) => {
                let elements: Vec<Vec<&Arr>> =
                    elements.iter().map(|e| e.iter().collect()).collect();
                self.fields(&mut body, names, &elements);
            }
            Arr::Cell(items) => items.iter().for_each(|a| body.extend(self.matrix("", a))),
            Arr::Bare(_) => {}
        }
        let mut out = Vec::new();
        self.element(&mut out, 14, &body);
        out
    }

    fn fields(&self, body: &mut Vec<u8>, names: &[String], elements: &[Vec<&Arr>]) {
        let len = names.iter().map(|n| n.len() + 1).max().unwrap_or(1).max(8);
        self.element(body, 5, &self.u32(len as u32));
        let mut packed = Vec::new();
        for n in names {
            packed.extend(n.as_bytes());
            packed.resize(packed.len() + len - n.len(), 0);
        }
        self.element(body, 1, &packed);
        for e in elements {
            e.iter().for_each(|a| body.extend(self.matrix("", a)));
        }
    }

    fn encode(&self, ty: u32, data: &[f64]) -> Vec<u8> {
        let b = self.big;
        macro_rules! put {
            ($t:ty) => {
                data.iter()
                    .flat_map(|&x| {
                        if b {
                            (x as $t).to_be_bytes()
                        } else {
                            (x as $t).to_le_bytes()
                        }
                        .to_vec()
                    })
                    .collect()
            };
        }
        match ty {
            1 => put!(i8),
            2 => put!(u8),
            3 => put!(i16),
            4 => put!(u16),
            5 => put!(i32),
            6 => put!(u32),
            7 => put!(f32),
            12 => put!(i64),
            13 => put!(u64),
            _ => put!(f64),
        }
    }
}

const WRITERS: [Writer; 4] = [
    Writer {
        big: false,
        compress: false,
    },
    Writer {
        big: false,
        compress: true,
    },
    Writer {
        big: true,
        compress: false,
    },
    Writer {
        big: true,
        compress: true,
    },
];

fn read(bytes: &[u8]) -> Result<FlightLog, LogError> {
    FlightLog::from_bytes("w.mat", bytes, "t")
}

#[test]
fn a_written_struct_with_time_and_plain_matrices_read_back_exactly() {
    let time = [0.0, 0.065, 0.13, 0.2];
    let values = [0.5, -1.0, 2.25, 1e-9, 3.0, 1.0, 1.0, 1.5];
    let m = [
        1.0, -2.0, 3.0, 4.0, 5.0, 6.0, -7.0, 8.0, 9.0, 10.0, 11.0, 12.0,
    ];
    let x = [0.5, 0.25, -0.125, 8.0];
    for w in &WRITERS {
        let bytes = w.file(&[
            ("states", with_time(&time, double(4, 2, &values))),
            (
                "m",
                Arr::Num {
                    class: 10,
                    ty: 3,
                    dims: vec![4, 3],
                    data: m.to_vec(),
                },
            ),
            (
                "x",
                Arr::Num {
                    class: 6,
                    ty: 7,
                    dims: vec![4, 1],
                    data: x.to_vec(),
                },
            ),
            ("kp", double(1, 1, &[2.4])),
            ("note", Arr::Char("hello".into())),
            (
                "c",
                Arr::Cell(vec![double(1, 1, &[1.0]), Arr::Char("a".into())]),
            ),
        ]);
        let log = read(&bytes).unwrap_or_else(|e| panic!("big {} zip {}: {e}", w.big, w.compress));
        let names = ["states:1", "states:2", "m:1", "m:2", "m:3", "x"];
        assert_eq!(log.column_names(), names);
        assert_eq!(log.time(), &time);
        assert_eq!(log.time_name(), "t");
        assert_eq!(log.column("states:2").ok(), values.get(4..));
        assert_eq!(log.column("m:3").ok(), m.get(8..));
        assert_eq!(log.column("x:1").ok(), Some(&x[..]));
        assert_eq!(log.dropped_leading_rows(), 0);
    }
}

#[test]
fn every_mat_numeric_type_converts_to_f64() {
    let data = [1.0, 2.0, 100.0, 7.0];
    for ty in [1, 2, 3, 4, 5, 6, 7, 9, 12, 13] {
        let w = &WRITERS[(ty as usize) % 4];
        let bytes = w.file(&[
            ("t", double(4, 1, &[0.0, 1.0, 2.0, 3.0])),
            (
                "h",
                Arr::Num {
                    class: 6,
                    ty,
                    dims: vec![4, 1],
                    data: data.to_vec(),
                },
            ),
        ]);
        let log = read(&bytes).unwrap_or_else(|e| panic!("type {ty}: {e}"));
        assert_eq!(log.column("h").ok(), Some(&data[..]), "type {ty}");
    }
}

#[test]
fn a_plain_time_vector_may_be_a_row_named_t_or_time() {
    for name in ["t", "time", "tout"] {
        let bytes = WRITERS[0].file(&[
            (name, double(1, 3, &[0.0, 0.5, 1.0])),
            ("h", double(3, 1, &[1.0, 2.0, 3.0])),
            ("v", double(1, 3, &[4.0, 5.0, 6.0])),
        ]);
        let log = read(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(log.time_name(), name);
        assert_eq!(log.column_names(), vec!["h", "v"]);
    }
}

#[test]
fn leading_zero_rows_of_a_mat_file_are_dropped() {
    let time = [0.0, 0.1, 0.2, 0.3];
    let values = [0.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 5.0];
    let log =
        read(&WRITERS[1].file(&[("s", with_time(&time, double(4, 2, &values)))])).expect("valid");
    assert_eq!(log.dropped_leading_rows(), 2);
    assert_eq!(log.time(), &[0.2, 0.3]);
}

#[test]
fn struct_array_signals_number_their_columns_on() {
    let time = [0.0, 1.0];
    let signals = Arr::StructArray(
        vec!["values".into()],
        vec![
            vec![double(2, 1, &[1.0, 2.0])],
            vec![double(2, 2, &[3.0, 4.0, 5.0, 6.0])],
        ],
    );
    let swt = Arr::Struct(vec![
        ("time".into(), double(2, 1, &time)),
        ("signals".into(), signals),
    ]);
    let log = read(&WRITERS[0].file(&[("y", swt)])).expect("valid");
    assert_eq!(log.column_names(), vec!["y:1", "y:2", "y:3"]);
    assert_eq!(log.column("y:3").ok(), Some(&[5.0, 6.0][..]));
}

fn content_error(bytes: &[u8]) -> String {
    match read(bytes) {
        Err(LogError::MatContent { message, .. }) => message,
        other => panic!("expected a content error, got {other:?}"),
    }
}

#[test]
fn a_file_without_time_says_what_it_holds() {
    let msg = content_error(&WRITERS[0].file(&[("h", double(3, 1, &[1.0, 2.0, 3.0]))]));
    assert!(
        msg.contains("no time vector found") && msg.contains("h (3x1 numeric)"),
        "{msg}"
    );
    assert!(content_error(&WRITERS[0].file(&[])).contains("no variable"));
}

#[test]
fn a_matrix_of_another_length_is_a_dimension_mismatch() {
    let bytes = WRITERS[0].file(&[
        ("t", double(3, 1, &[0.0, 1.0, 2.0])),
        ("h", double(2, 2, &[1.0; 4])),
    ]);
    let msg = content_error(&bytes);
    assert!(
        msg.contains("dimension mismatch: h is 2x2, the time vector has 3 samples"),
        "{msg}"
    );
    let values = double(2, 1, &[1.0, 2.0]);
    let msg = content_error(&WRITERS[1].file(&[("s", with_time(&[0.0, 1.0, 2.0], values))]));
    assert!(msg.contains("dimension mismatch: s is 2x1"), "{msg}");
}

#[test]
fn non_finite_mat_samples_name_their_row_and_column() {
    let values = [1.0, 2.0, f64::NAN, 4.0, 5.0, 6.0];
    let bytes = WRITERS[2].file(&[("s", with_time(&[0.0, 1.0, 2.0], double(3, 2, &values)))]);
    let err = read(&bytes).expect_err("nan");
    assert!(
        matches!(&err, LogError::NonFinite { row: 3, column, .. } if column == "s:1"),
        "{err}"
    );
}

#[test]
fn unsupported_arrays_are_skipped_unless_needed() {
    let time = double(2, 1, &[0.0, 1.0]);
    let ok = WRITERS[0].file(&[
        ("t", time),
        ("h", double(2, 1, &[1.0, 2.0])),
        ("sp", Arr::Bare(5)),
        ("o", Arr::Bare(99)),
    ]);
    assert_eq!(read(&ok).expect("valid").column_names(), vec!["h"]);
    let swt = with_time(&[0.0, 1.0], Arr::Bare(5));
    let msg = content_error(&WRITERS[0].file(&[("s", swt)]));
    assert!(msg.contains("values is sparse array"), "{msg}");
}

#[test]
fn nesting_too_deep_is_an_error_not_a_stack_overflow() {
    let mut arr = double(1, 1, &[1.0]);
    for _ in 0..40 {
        arr = Arr::Cell(vec![arr]);
    }
    let bytes = WRITERS[1].file(&[("t", double(2, 1, &[0.0, 1.0])), ("deep", arr)]);
    match read(&bytes) {
        Err(LogError::Mat { message, .. }) => {
            assert!(message.contains("nested deeper"), "{message}")
        }
        other => panic!("unexpected {other:?}"),
    }
}

#[test]
fn two_structures_with_different_times_are_refused() {
    let a = with_time(&[0.0, 1.0], double(2, 1, &[1.0, 2.0]));
    let b = with_time(&[0.0, 2.0], double(2, 1, &[1.0, 2.0]));
    assert!(content_error(&WRITERS[0].file(&[("a", a), ("b", b)])).contains("b.time differs"));
}

#[test]
fn many_compressed_elements_share_one_inflation_budget() {
    // Three variables of 3 M zeros each inflate to 24 MB apiece: each alone is fine, together
    // they pass the file's 32 MiB budget and the file is refused, not decoded.
    let zeros = vec![0.0; 3_000_000];
    let w = Writer {
        big: false,
        compress: true,
    };
    let one = w.file(&[("a", double(3_000_000, 1, &zeros))]);
    assert!(super::mat::parse("one.mat", &one).is_ok());
    let three = w.file(&[
        ("a", double(3_000_000, 1, &zeros)),
        ("b", double(3_000_000, 1, &zeros)),
        ("c", double(3_000_000, 1, &zeros)),
    ]);
    let err = super::mat::parse("three.mat", &three).expect_err("over budget");
    assert!(
        err.to_string().contains("limit of 33554432 inflated bytes"),
        "{err}"
    );
}

#[test]
fn a_compressed_element_declaring_more_than_the_budget_is_refused_before_inflating() {
    // The inner tag says 64 M bytes follow; only the tag and a few bytes are really there,
    // so refusing it must come from the declaration, not from inflating it.
    let mut inner = 14u32.to_le_bytes().to_vec();
    inner.extend((64u32 << 20).to_le_bytes());
    inner.extend([0u8; 64]);
    let z = miniz_oxide::deflate::compress_to_vec_zlib(&inner, 6);
    let w = Writer {
        big: false,
        compress: false,
    };
    let mut bytes = w.file(&[]);
    bytes.extend(15u32.to_le_bytes());
    bytes.extend((z.len() as u32).to_le_bytes());
    bytes.extend(z);
    let err = super::mat::parse("bomb.mat", &bytes).expect_err("bomb");
    assert!(err.to_string().contains("declares 67108872 bytes"), "{err}");
}

#[test]
fn int8_data_that_would_decode_past_the_value_budget_is_refused_before_decoding() {
    let n = 5_000_000;
    let arr = Arr::Num {
        class: 8,
        ty: 1,
        dims: vec![n, 1],
        data: vec![0.0; n],
    };
    let bytes = Writer {
        big: false,
        compress: true,
    }
    .file(&[("x", arr)]);
    assert!(bytes.len() < 100_000, "{} compressed bytes", bytes.len());
    let err = super::mat::parse("wide.mat", &bytes).expect_err("over budget");
    assert!(
        err.to_string().contains("limit of 4194304 decoded values"),
        "{err}"
    );
}
