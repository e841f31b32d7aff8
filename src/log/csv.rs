//! Parses delimited text (a header row, then one numeric row per sample) into a raw table.
//!
//! The delimiter is `,`, unless the header line holds no comma: then `;` if it holds one,
//! else a tab if it holds one. Fields are trimmed, a UTF-8 byte-order mark is skipped, blank
//! (or white-space only) lines are skipped, and quoting follows RFC 4180. Rows are named by
//! their line number in the file (header = line 1, as an editor shows it), so a quoted field
//! spanning lines or blank lines do not shift the numbers.

use super::validate::RawTable;
use super::LogError;
use super::MAX_COLUMNS;
use ::csv::{ByteRecord, ReaderBuilder};
use std::collections::HashSet;

/// Parses `bytes` into a table whose time column is `time_column`; checks the shape and
/// that every field is a finite number, leaving time order and quirks to the validator.
///
/// A large file without quotes is read in pieces on several threads: without quotes every
/// line break ends a record, so the rows after the header split at line breaks into pieces
/// that read alone, each knowing the line it starts at. The first error in file order is
/// the one reported, as when read in one piece.
pub(crate) fn parse(file: &str, bytes: &[u8], time_column: &str) -> Result<RawTable, LogError> {
    let cores = crate::par::cores(8);
    parse_in_pieces(file, bytes, time_column, cores, PIECE_BYTES)
}

/// [`parse`], reading the rows in at most `most` pieces of at least `least` bytes.
fn parse_in_pieces(
    file: &str,
    bytes: &[u8],
    time_column: &str,
    most: usize,
    least: usize,
) -> Result<RawTable, LogError> {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(LogError::Empty { file: file.into() });
    }
    let delimiter = delimiter(bytes);
    let (names, body_start) = header(file, bytes, delimiter)?;
    let time_index = find_time(file, &names, time_column)?;
    // Without a quote a record is a line, and the rows are split here without the crate.
    let plain = memchr::memchr(b'"', &bytes[body_start..]).is_none();
    let pieces = pieces(bytes, body_start, if plain { most } else { 1 }, least);
    let read = |&(start, end): &(usize, usize)| {
        // The line the piece starts on, counted from the file's start.
        let before = LineCounter::default().line_at(bytes, start) - 1;
        let piece = &bytes[start..end];
        if plain {
            read_plain_rows(file, piece, before, delimiter, &names)
        } else {
            read_rows(file, piece, before, delimiter, &names)
        }
    };
    let mut parts = if pieces.len() == 1 {
        vec![read(&pieces[0])]
    } else {
        std::thread::scope(|scope| {
            let handles: Vec<_> = pieces[1..]
                .iter()
                .map(|piece| scope.spawn(move || read(piece)))
                .collect();
            let mut parts = vec![read(&pieces[0])];
            parts.extend(
                handles
                    .into_iter()
                    .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p))),
            );
            parts
        })
    }
    .into_iter();
    let (mut cols, mut rows) = parts
        .next()
        .unwrap_or_else(|| Ok((Vec::new(), Vec::new())))?;
    for part in parts {
        let (more_cols, more_rows) = part?;
        for (col, more) in cols.iter_mut().zip(more_cols) {
            col.extend_from_slice(&more);
        }
        rows.extend_from_slice(&more_rows);
    }
    Ok(split_time(file, names, cols, time_index, rows))
}

/// The header's names (trimmed) and the byte its rows start at: the first record with a
/// field not blank. A header line without quotes or a lone carriage return is split here (as
/// the crate would split it); any other goes through the crate.
fn header(file: &str, bytes: &[u8], delimiter: u8) -> Result<(Vec<String>, usize), LogError> {
    let (names, body_start) = match plain_header(bytes, delimiter) {
        Some(found) => found,
        None => crate_header(file, bytes, delimiter)?,
    };
    if names.len() > MAX_COLUMNS {
        return Err(LogError::TooManyColumns {
            file: file.into(),
            found: names.len(),
            limit: MAX_COLUMNS,
        });
    }
    Ok((names, body_start))
}

/// [`header`] split by hand: `None` where a line up to the header has a quote or a lone
/// carriage return, or no line has a field that is not blank (left to the crate).
fn plain_header(bytes: &[u8], delimiter: u8) -> Option<(Vec<String>, usize)> {
    let mut from = 0;
    while from < bytes.len() {
        let end = memchr::memchr(b'\n', &bytes[from..]).map_or(bytes.len(), |at| from + at);
        let line = &bytes[from..end];
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        if memchr::memchr2(b'"', b'\r', line).is_some() {
            return None;
        }
        let fields = line.split(|&b| b == delimiter);
        if fields.clone().any(|f| !trim(f).is_empty()) {
            return Some((names(fields), (end + 1).min(bytes.len())));
        }
        from = end + 1;
    }
    None
}

/// [`header`] read by the csv crate (quotes, a lone carriage return).
fn crate_header(file: &str, bytes: &[u8], delimiter: u8) -> Result<(Vec<String>, usize), LogError> {
    let mut reader = reader(bytes, delimiter);
    let mut header = ByteRecord::new();
    let mut lines = LineCounter::default();
    if next_record(file, bytes, 0, &mut reader, &mut lines, &mut header)?.is_none() {
        return Err(LogError::Empty { file: file.into() });
    }
    let names = names(header.iter());
    Ok((names, (reader.position().byte() as usize).min(bytes.len())))
}

/// The header's fields as column names, trimmed.
fn names<'a>(fields: impl Iterator<Item = &'a [u8]>) -> Vec<String> {
    fields
        .map(|f| String::from_utf8_lossy(trim(f)).into_owned())
        .collect()
}

/// Pieces at least this long are worth a thread of their own.
const PIECE_BYTES: usize = 4 << 20;

/// The byte ranges the rows from `start` on are read in: up to `most` of at least `least`
/// bytes each, split just after line breaks (so only for rows without quotes).
fn pieces(bytes: &[u8], start: usize, most: usize, least: usize) -> Vec<(usize, usize)> {
    let body = &bytes[start..];
    let n = most.min(body.len() / least.max(1)).max(1);
    if n == 1 {
        return vec![(start, bytes.len())];
    }
    let mut bounds = vec![start];
    for k in 1..n {
        let guess = (start + body.len() * k / n).max(*bounds.last().unwrap_or(&start));
        match memchr::memchr(b'\n', &bytes[guess..]) {
            Some(at) => bounds.push(guess + at + 1),
            None => break,
        }
    }
    bounds.push(bytes.len());
    bounds.dedup();
    bounds.windows(2).map(|w| (w[0], w[1])).collect()
}

/// A csv reader of `bytes` with the file's delimiter: no header row, rows of any length (a
/// ragged row is reported by its line, here, not by the crate).
fn reader(bytes: &[u8], delimiter: u8) -> ::csv::Reader<&[u8]> {
    ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .delimiter(delimiter)
        .from_reader(bytes)
}

/// Refills `record` with the next non-blank record of `bytes`, returning its line in the
/// file (`bytes` start after line `before`).
fn next_record(
    file: &str,
    bytes: &[u8],
    before: u64,
    reader: &mut ::csv::Reader<&[u8]>,
    lines: &mut LineCounter,
    record: &mut ByteRecord,
) -> Result<Option<u64>, LogError> {
    loop {
        match reader.read_byte_record(record) {
            Ok(false) => return Ok(None),
            Err(e) => return Err(csv_error(file, before, &e)),
            Ok(true) if is_blank(record) => continue,
            Ok(true) => {
                // The crate's position is where it began reading: before skipped blank lines.
                let mut byte = record.position().map_or(0, |p| p.byte() as usize);
                while matches!(bytes.get(byte), Some(b'\n' | b'\r')) {
                    byte += 1;
                }
                return Ok(Some(before + lines.line_at(bytes, byte)));
            }
        }
    }
}

/// The numeric rows of `piece`, whose first line is line `before + 1` of the file: one column
/// per name, and each row's line.
fn read_rows(
    file: &str,
    piece: &[u8],
    before: u64,
    delimiter: u8,
    names: &[String],
) -> Result<(Vec<Vec<f64>>, Vec<u64>), LogError> {
    let mut reader = reader(piece, delimiter);
    // One record, refilled row after row: no allocation per row.
    let mut record = ByteRecord::new();
    let mut lines = LineCounter::default();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    let mut rows = Vec::new();
    while let Some(line) = next_record(file, piece, before, &mut reader, &mut lines, &mut record)? {
        if record.len() != names.len() {
            return Err(LogError::RaggedRow {
                file: file.into(),
                row: line,
                expected: names.len(),
                found: record.len(),
            });
        }
        for ((field, name), col) in record.iter().zip(names).zip(cols.iter_mut()) {
            col.push(number(file, line, name, field)?);
        }
        rows.push(line);
    }
    Ok((cols, rows))
}

/// `,` unless the first non-blank line (the header) has none; then `;`, then tab.
fn delimiter(bytes: &[u8]) -> u8 {
    let mut lines = bytes.split(|&b| b == b'\n');
    let first = lines
        .find(|l| !l.iter().all(u8::is_ascii_whitespace))
        .unwrap_or_default();
    if first.contains(&b',') {
        b','
    } else if first.contains(&b';') {
        b';'
    } else if first.contains(&b'\t') {
        b'\t'
    } else {
        b','
    }
}

/// A white-space-only line reads as one blank field (the csv crate already skips empty lines).
fn is_blank(record: &ByteRecord) -> bool {
    record.iter().all(|f| trim(f).is_empty())
}

/// A field without the ASCII white space around it.
fn trim(field: &[u8]) -> &[u8] {
    field.trim_ascii()
}

/// Line numbers from byte offsets (the csv crate's own line count skips blank lines).
/// Records come in order, so each call only scans the bytes since the previous one.
#[derive(Default)]
struct LineCounter {
    byte: usize,
    line: u64,
}

impl LineCounter {
    /// The 1-based line of byte `at`; `\n`, `\r\n` and a lone `\r` each end a line.
    fn line_at(&mut self, bytes: &[u8], at: usize) -> u64 {
        let from = self.byte.min(bytes.len());
        let span = bytes
            .get(from..at.max(from).min(bytes.len()))
            .unwrap_or_default();
        // Newlines are counted by SIMD; the lone carriage returns (old Mac files) are looked
        // for only where the span has a `\r` at all.
        self.line += memchr::memchr_iter(b'\n', span).count() as u64;
        if memchr::memchr(b'\r', span).is_some() {
            for (i, &b) in span.iter().enumerate() {
                if b == b'\r' && bytes.get(from + i + 1) != Some(&b'\n') {
                    self.line += 1;
                }
            }
        }
        self.byte = from + span.len();
        self.line + 1
    }
}

/// [`read_rows`] for rows without quotes, split here: a record is a line (ended by `\n`,
/// `\r\n` or a lone `\r`), a field what lies between delimiters. The same rows, lines and
/// errors as the crate's reading, at about twice its speed: one pass over each line, text
/// checked as UTF-8 once per piece rather than once per field.
fn read_plain_rows(
    file: &str,
    piece: &[u8],
    before: u64,
    delimiter: u8,
    names: &[String],
) -> Result<(Vec<Vec<f64>>, Vec<u64>), LogError> {
    let Ok(text) = std::str::from_utf8(piece) else {
        // Some field is not text: the crate's reading finds it and says which.
        return read_rows(file, piece, before, delimiter, names);
    };
    // At most one row per line: the columns are sized once (a count by SIMD), not grown.
    let most = memchr::memchr_iter(b'\n', piece).count() + 1;
    let mut cols: Vec<Vec<f64>> = (0..names.len()).map(|_| Vec::with_capacity(most)).collect();
    let mut rows = Vec::with_capacity(most);
    let mut values = Vec::with_capacity(names.len());
    let mut line = before;
    let carriage_returns = memchr::memchr(b'\r', piece).is_some();
    let mut from = 0;
    let ends = memchr::memchr_iter(b'\n', piece).chain([piece.len()]);
    for end in ends {
        let ended_by_lf = text.get(from..end).unwrap_or_default();
        from = end + 1;
        let ended_by_lf = ended_by_lf.strip_suffix('\r').unwrap_or(ended_by_lf);
        // A lone carriage return (an old Mac file) ends a line too; a line without one is
        // one row, not split (a split by a predicate would decode every character).
        let lone_cr = carriage_returns && memchr::memchr(b'\r', ended_by_lf.as_bytes()).is_some();
        let one = (!lone_cr).then_some(ended_by_lf);
        let split = lone_cr.then(|| ended_by_lf.split('\r'));
        for row in one.into_iter().chain(split.into_iter().flatten()) {
            line += 1;
            // A row of plain decimals (nearly every row) is read in one pass; any other
            // (blank, ragged, another number's form, a bad field) is read field by field below.
            if plain_decimals(row.as_bytes(), delimiter, &mut cols) {
                rows.push(line);
                continue;
            }
            values.clear();
            let (mut found, mut blank, mut bad) = (0, true, None);
            for field in fields(row, delimiter) {
                let field = field.trim_ascii();
                found += 1;
                if field.is_empty() {
                    bad = bad.or(Some(found - 1));
                    continue;
                }
                blank = false;
                match decimal(field.as_bytes()).map_or_else(|| field.parse::<f64>(), Ok) {
                    Ok(x) if x.is_finite() => values.push(x),
                    _ => bad = bad.or(Some(found - 1)),
                }
            }
            // A line of white space and delimiters only is a blank record, skipped.
            if blank {
                continue;
            }
            if found != names.len() {
                return Err(LogError::RaggedRow {
                    file: file.into(),
                    row: line,
                    expected: names.len(),
                    found,
                });
            }
            if let Some(i) = bad {
                let field = fields(row, delimiter).nth(i).unwrap_or_default();
                return Err(number(file, line, &names[i], field.as_bytes())
                    .err()
                    .unwrap_or_else(|| LogError::NonNumeric {
                        file: file.into(),
                        row: line,
                        column: names[i].clone(),
                        value: field.trim_ascii().into(),
                    }));
            }
            for (col, &x) in cols.iter_mut().zip(&values) {
                col.push(x);
            }
            rows.push(line);
        }
    }
    Ok((cols, rows))
}

/// A plain decimal (an optional sign, digits, an optional point and digits, nothing else) whose
/// digits make an integer m ≤ 2⁵³ with at most 22 of them after the point: m / 10ᵏ, both
/// exact in binary, and one IEEE division rounds their quotient correctly, so the value is
/// the one `str::parse` gives, bit for bit (Clinger's fast path). Anything else (an
/// exponent, more digits, `inf`, a stray character) is `None`, left to `str::parse`.
fn decimal(field: &[u8]) -> Option<f64> {
    match decimal_at(field, 0)? {
        (x, end) if end == field.len() => Some(x),
        _ => None,
    }
}

/// The plain decimal of [`decimal`] that starts at `bytes[from]`, and the index of the first
/// byte after it (the first that is neither a digit nor the first point).
fn decimal_at(bytes: &[u8], from: usize) -> Option<(f64, usize)> {
    const POW10: [f64; 23] = [
        1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
        1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
    ];
    let (negative, mut i) = match bytes.get(from) {
        Some(b'-') => (true, from + 1),
        Some(b'+') => (false, from + 1),
        _ => (false, from),
    };
    // The digits before the point and after it; m wraps past 19 digits, which are refused.
    let digit = |i: usize| {
        bytes
            .get(i)
            .map(|b| b.wrapping_sub(b'0'))
            .filter(|&d| d < 10)
    };
    let mut m = 0u64;
    let start = i;
    while let Some(d) = digit(i) {
        m = m.wrapping_mul(10).wrapping_add(u64::from(d));
        i += 1;
    }
    let mut count = i - start;
    let mut after = 0;
    if bytes.get(i) == Some(&b'.') {
        i += 1;
        let point = i;
        while let Some(d) = digit(i) {
            m = m.wrapping_mul(10).wrapping_add(u64::from(d));
            i += 1;
        }
        after = i - point;
        count += after;
    }
    if count == 0 || count > 19 || m > 1 << 53 || after >= POW10.len() {
        return None;
    }
    let x = m as f64 / POW10[after];
    Some((if negative { -x } else { x }, i))
}

/// The fields of `row`, every one a plain decimal of [`decimal`] (white space around it, not
/// the delimiter, allowed), one per column, pushed onto `cols` in one pass: `false`, with
/// `cols` as they were, at the first field that is not (blank, another form) or when the
/// fields are not one per column. What is pushed is what [`read_plain_rows`]'s field-by-field
/// reading gives the same fields.
fn plain_decimals(row: &[u8], delimiter: u8, cols: &mut [Vec<f64>]) -> bool {
    let space = |b: u8| b != delimiter && b.is_ascii_whitespace();
    let mut i = 0;
    let mut k = 0;
    let whole = loop {
        while row.get(i).is_some_and(|&b| space(b)) {
            i += 1;
        }
        let Some(col) = cols.get_mut(k) else {
            break false;
        };
        let Some((x, end)) = decimal_at(row, i) else {
            break false;
        };
        col.push(x);
        k += 1;
        i = end;
        while row.get(i).is_some_and(|&b| space(b)) {
            i += 1;
        }
        match row.get(i) {
            None => break k == cols.len(),
            Some(&b) if b == delimiter => i += 1,
            Some(_) => break false,
        }
    };
    if !whole {
        for col in &mut cols[..k] {
            col.pop();
        }
    }
    whole
}

/// The fields of `row` between `delimiter`s (an ASCII byte, so every split falls between
/// characters), found by a plain byte scan: fields are short, and a search per field costs
/// more than the bytes it skips.
fn fields(row: &str, delimiter: u8) -> impl Iterator<Item = &str> {
    let bytes = row.as_bytes();
    let mut start = Some(0);
    std::iter::from_fn(move || {
        let from = start?;
        let rest = bytes.get(from..).unwrap_or_default();
        let end = rest.iter().position(|&b| b == delimiter).map(|p| from + p);
        start = end.map(|e| e + 1);
        row.get(from..end.unwrap_or(bytes.len()))
    })
}

/// The csv crate's line here may undercount blank lines: with flexible records and byte
/// records hardly any error is left for it to report.
fn csv_error(file: &str, before: u64, e: &::csv::Error) -> LogError {
    LogError::Csv {
        file: file.into(),
        row: before + e.position().map_or(0, |p| p.line()),
        message: e.to_string(),
    }
}

/// Blank and repeated header names are rejected here, before the time column is looked up;
/// one pass with a set, so a wide header costs time in proportion to its width.
fn find_time(file: &str, names: &[String], time_column: &str) -> Result<usize, LogError> {
    let mut seen = HashSet::with_capacity(names.len());
    for (i, name) in names.iter().enumerate() {
        if name.is_empty() {
            return Err(LogError::BlankColumnName {
                file: file.into(),
                column: i + 1,
            });
        }
        if !seen.insert(name.as_str()) {
            return Err(LogError::DuplicateColumn {
                file: file.into(),
                column: name.clone(),
            });
        }
    }
    names
        .iter()
        .position(|n| n == time_column)
        .ok_or_else(|| LogError::MissingColumn {
            file: file.into(),
            column: time_column.into(),
            available: names.to_vec(),
        })
}

/// A field as a finite `f64`; the error keeps the field's text as written.
fn number(file: &str, row: u64, column: &str, field: &[u8]) -> Result<f64, LogError> {
    let field = trim(field);
    // The common case parses the bytes as they are; only a bad field is turned into text
    // for its message.
    if let Some(x) = decimal(field).or_else(|| {
        std::str::from_utf8(field)
            .ok()
            .and_then(|t| t.parse::<f64>().ok())
    }) {
        if x.is_finite() {
            return Ok(x);
        }
    }
    let text = String::from_utf8_lossy(field);
    let bad = |non_finite: bool| {
        let (file, column, value) = (file.into(), column.into(), text.to_string());
        if non_finite {
            LogError::NonFinite {
                file,
                row,
                column,
                value,
            }
        } else {
            LogError::NonNumeric {
                file,
                row,
                column,
                value,
            }
        }
    };
    match text.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        Ok(_) => Err(bad(true)),
        Err(_) => Err(bad(false)),
    }
}

fn split_time(
    file: &str,
    names: Vec<String>,
    mut cols: Vec<Vec<f64>>,
    time_index: usize,
    rows: Vec<u64>,
) -> RawTable {
    let time = if time_index < cols.len() {
        cols.remove(time_index)
    } else {
        Vec::new()
    };
    let time_name = names.get(time_index).cloned().unwrap_or_default();
    let columns = names
        .into_iter()
        .enumerate()
        .filter(|(i, _)| *i != time_index)
        .map(|(_, n)| n)
        .zip(cols)
        .collect();
    RawTable {
        file: file.into(),
        time_name,
        time,
        columns,
        rows,
    }
}

#[cfg(test)]
mod tests {
    use super::{decimal, parse_in_pieces, pieces};
    use crate::log::{FlightLog, LogError};

    fn read(text: &str) -> Result<FlightLog, LogError> {
        FlightLog::from_csv("f.csv", text.as_bytes(), "t")
    }

    /// The fast path against `str::parse`, the independent truth: wherever it gives a value,
    /// it is the one `str::parse` gives, bit for bit; and on the plain decimals logs are made of
    /// it does give one. Random values printed as loggers print them (0 to 17 places, signs,
    /// tiny and huge magnitudes), random strings of digits, points and signs, and the edges.
    #[test]
    fn the_decimal_fast_path_gives_what_str_parse_gives_bit_for_bit() {
        let mut rng = crate::synth::Rng::new(3);
        let agree = |t: &str| {
            if let Some(x) = decimal(t.as_bytes()) {
                let y: f64 = t
                    .parse()
                    .unwrap_or_else(|_| panic!("{t:?}: str::parse refuses it"));
                assert_eq!(x.to_bits(), y.to_bits(), "{t:?}: {x:e} against {y:e}");
                true
            } else {
                false
            }
        };
        let mut taken = 0;
        for _ in 0..200_000 {
            let magnitude = 10f64.powf(12.0 * rng.uniform() - 6.0);
            let x = (rng.uniform() - 0.5) * magnitude;
            let places = (rng.bits() % 18) as usize;
            let t = format!("{x:.places$}");
            taken += usize::from(agree(&t));
        }
        // Every one with at most 15 significant digits and 22 places fits the fast path.
        assert!(
            taken > 150_000,
            "only {taken} of 200 000 taken by the fast path"
        );
        let alphabet = b"0123456789.-+e ";
        for _ in 0..200_000 {
            let len = 1 + (rng.bits() % 24) as usize;
            let t: String = (0..len)
                .map(|_| alphabet[(rng.bits() % alphabet.len() as u64) as usize] as char)
                .collect();
            agree(&t);
        }
        for t in [
            "0",
            "-0",
            "+0",
            "-0.0",
            ".5",
            "5.",
            "+.5",
            "-.5",
            "9007199254740992",
            "9007199254740993",
            "0.1",
            "0.30000000000000004",
            "1.0000000000000000000001",
            "123456789012345678",
            "0.0000000000000000000001",
            "4503599627370496.5",
        ] {
            agree(t);
        }
        for t in [
            "", "-", "+", ".", "-.", "1.2.3", "1e5", "inf", "nan", "0x10", "1,5", "--1",
        ] {
            assert!(decimal(t.as_bytes()).is_none(), "{t:?}");
        }
        // Past 2^53 the fast path steps aside rather than round the integer first.
        assert!(decimal(b"9007199254740993").is_none());
    }

    #[test]
    fn a_plain_csv_reads_in_source_order_with_time_anywhere() {
        let log = read("h,t,u\n1,0,3\n2,0.5,4\n").expect("valid");
        assert_eq!(log.time(), &[0.0, 0.5]);
        assert_eq!(log.column_names(), vec!["h", "u"]);
        assert_eq!(log.column("u").expect("u"), &[3.0, 4.0]);
    }

    #[test]
    fn semicolons_tabs_crlf_bom_and_padding_are_accepted() {
        for text in [
            "t;h\r\n0;1\r\n1;2\r\n",
            "t\th\n0\t1\n1\t2\n",
            "\u{feff} t , h \n 0 , 1 \n 1 , 2 \n\n",
            "\n\nt;h\n0;1\n;\n1;2\n",
        ] {
            let log = read(text).unwrap_or_else(|e| panic!("{text:?}: {e}"));
            assert_eq!(log.column("h").expect("h"), &[1.0, 2.0], "{text:?}");
        }
    }

    #[test]
    fn ragged_row_is_reported_with_its_line_number() {
        match read("t,h\n0,1\n1,2\n2\n") {
            Err(LogError::RaggedRow {
                file,
                row,
                expected,
                found,
            }) => assert_eq!((file.as_str(), row, expected, found), ("f.csv", 4, 2, 1)),
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn a_non_numeric_field_is_reported_with_line_column_and_text() {
        let err = read("t,h,u\n0,1,2\n\n1,x1,3\n").expect_err("bad");
        assert_eq!(
            err.to_string(),
            "f.csv: line 4, column 'h': 'x1' is not a number"
        );
        assert!(matches!(err, LogError::NonNumeric { row: 4, .. }));
    }

    #[test]
    fn an_empty_field_is_non_numeric() {
        let err = read("t,h\n0,1\n1,\n").expect_err("bad");
        assert!(matches!(err, LogError::NonNumeric { row: 3, ref value, .. } if value.is_empty()));
    }

    #[test]
    fn nan_and_infinity_are_non_finite_at_their_line_and_column() {
        let err = read("t,h\n0,1\n1,NaN\n").expect_err("nan");
        assert!(
            matches!(&err, LogError::NonFinite { row: 3, column, value, .. } if column == "h" && value == "NaN")
        );
        let err = read("t,h\n0,1\ninf,2\n").expect_err("inf");
        assert!(matches!(&err, LogError::NonFinite { row: 3, column, .. } if column == "t"));
    }

    #[test]
    fn time_going_back_is_reported_at_its_line() {
        match read("t,h\n0,1\n0.2,2\n0.1,3\n") {
            Err(LogError::TimeNotIncreasing {
                row,
                previous,
                value,
                ..
            }) => assert_eq!((row, previous, value), (4, 0.2, 0.1)),
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn line_numbers_count_quoted_line_breaks_and_dropped_rows() {
        let err = read("\"t\",\"h\nheight\"\n0,0\n0,0\n1,1\n1,2\n").expect_err("repeat");
        assert!(
            matches!(err, LogError::TimeNotIncreasing { row: 6, .. }),
            "{err}"
        );
    }

    #[test]
    fn a_missing_time_column_lists_the_header() {
        match read("time,h\n0,1\n1,2\n") {
            Err(LogError::MissingColumn {
                column, available, ..
            }) => {
                assert_eq!(column, "t");
                assert_eq!(available, vec!["time", "h"]);
            }
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn empty_header_only_blank_and_duplicate_names_are_rejected() {
        assert!(matches!(read(""), Err(LogError::Empty { .. })));
        assert!(matches!(read(" \n\n"), Err(LogError::Empty { .. })));
        assert!(matches!(
            read("t,h\n"),
            Err(LogError::TooFewSamples { found: 0, .. })
        ));
        assert!(matches!(
            read("t,h,\n0,1,\n"),
            Err(LogError::BlankColumnName { column: 3, .. })
        ));
        assert!(matches!(
            read("t,h,h\n0,1,2\n1,2,3\n"),
            Err(LogError::DuplicateColumn { column, .. }) if column == "h"
        ));
        assert!(matches!(read("t\n0\n1\n"), Err(LogError::NoSignals { .. })));
    }

    #[test]
    fn a_header_wider_than_the_limit_is_refused_naming_the_limit() {
        let wide: Vec<String> = (0..=crate::log::MAX_COLUMNS)
            .map(|i| format!("c{i}"))
            .collect();
        let text = format!("t,{}\n", wide.join(","));
        match read(&text) {
            Err(e @ LogError::TooManyColumns { .. }) => {
                assert!(e.to_string().contains("1024"), "{e}");
                assert_eq!(e.code(), "too_many_columns");
            }
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn a_duplicate_at_the_end_of_a_wide_header_is_found() {
        let mut names: Vec<String> = (0..1000).map(|i| format!("c{i}")).collect();
        names.push("c3".into());
        let text = format!("t,{}\n", names.join(","));
        assert!(
            matches!(read(&text), Err(LogError::DuplicateColumn { column, .. }) if column == "c3")
        );
    }

    #[test]
    fn leading_zero_rows_at_a_repeated_time_are_dropped_and_counted() {
        let log = read("t,h,u\n0,0,0\n0,0,0\n0,0,0\n0.1,0,0\n0.2,1,0\n0.3,1,1\n").expect("valid");
        assert_eq!(log.dropped_leading_rows(), 2);
        assert_eq!(log.time(), &[0.0, 0.1, 0.2, 0.3]);
    }

    #[test]
    fn a_csv_that_starts_at_rest_keeps_its_zero_rows() {
        let log = read("t,h,u\n0,0,0\n0.1,0,0\n0.2,0,1\n0.3,0.5,1\n").expect("valid");
        assert_eq!(log.dropped_leading_rows(), 0);
        assert_eq!(log.len(), 4);
    }

    #[test]
    fn a_csv_round_trips_through_to_csv() {
        let text = "time,h,\"x,y\"\n0,0.1,1e-300\n0.065,1.0000000000000002,-3\n0.13,2,7.5\n";
        let log = FlightLog::from_csv("r.csv", text.as_bytes(), "time").expect("valid");
        let again = FlightLog::from_csv("r.csv", log.to_csv().as_bytes(), "time").expect("again");
        assert_eq!(again.time(), log.time());
        assert_eq!(again.column_names(), log.column_names());
        for name in log.column_names() {
            assert_eq!(again.column(name).expect("c"), log.column(name).expect("c"));
        }
        assert_eq!(again.to_csv(), log.to_csv());
        assert!(log.to_csv().starts_with("time,h,\"x,y\"\n0,0.1,1e-300\n"));
    }

    /// Rows without quotes split by hand read as the csv crate reads them: the same numbers,
    /// lines, and errors, over line ends of every kind, blank and padded lines, and each error.
    #[test]
    fn plain_rows_read_as_the_crate_reads_them() {
        let names: Vec<String> = ["t", "h", "u"].map(String::from).to_vec();
        let texts = [
            "0,1,2\n1,2,3\n",
            "0,1,2\r\n\r\n  1 , 2 ,3\r\n",
            "0,1,2\r1,2,3\r\r2,3,4",
            "\n \t \n, ,\n0;1,2\n",
            "0,1,2\n1,2\n",
            "0,1,2\n1,2,3,4\n",
            "0,1,2\n1,,3\n",
            "0,1,2\n1,x,3\n",
            "0,1,2\n1,inf,3\n",
            "0,1,2\n\n\n1,2,3\n\r\n9,1e400,2",
            "0,1,2,\n",
            "",
        ];
        let not_text: &[u8] = b"0,1,2\n1,\xff,3\n";
        for text in texts.iter().map(|t| t.as_bytes()).chain([not_text]) {
            assert_both_readers_agree(text, 7, &names);
        }
    }

    /// The hand-split and the crate's readings of `text` (starting after line `before`) give
    /// the same rows and lines, or the same error.
    fn assert_both_readers_agree(text: &[u8], before: u64, names: &[String]) {
        let plain = super::read_plain_rows("f.csv", text, before, b',', names);
        let crate_ = super::read_rows("f.csv", text, before, b',', names);
        let show = String::from_utf8_lossy(text);
        match (plain, crate_) {
            (Ok(a), Ok(b)) => assert_eq!(a, b, "{show:?}"),
            (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string(), "{show:?}"),
            (a, b) => panic!("{show:?}: {a:?} against {b:?}"),
        }
    }

    /// The same agreement over 20 000 random edits of a small table: bytes replaced,
    /// inserted or deleted from the characters that matter to a reader.
    #[test]
    fn plain_rows_and_the_crate_agree_on_random_edits() {
        let names: Vec<String> = ["t", "h", "u"].map(String::from).to_vec();
        let base = b"0,1.5,2\n0.1, -2e-3 ,3\r\n0.2,4,5\n\n0.3,6,7\n".to_vec();
        let mut edits = RandomEdits::new(0x2545_f491_4f6c_dd1d, b",\n\r \t1.e-+x;");
        for _ in 0..20_000 {
            assert_both_readers_agree(&edits.of(&base), 1, &names);
        }
    }

    /// One to three random edits (a byte replaced, removed or inserted) of a text, the bytes
    /// drawn from an alphabet, by the seeded generator: the same edits on every run.
    struct RandomEdits {
        rng: crate::synth::Rng,
        alphabet: &'static [u8],
    }

    impl RandomEdits {
        fn new(seed: u64, alphabet: &'static [u8]) -> Self {
            Self {
                rng: crate::synth::Rng::new(seed),
                alphabet,
            }
        }

        fn next(&mut self, n: usize) -> usize {
            (self.rng.bits() % n as u64) as usize
        }

        fn of(&mut self, base: &[u8]) -> Vec<u8> {
            let mut text = base.to_vec();
            for _ in 0..1 + self.next(3) {
                let at = self.next(text.len() + 1);
                let byte = self.alphabet[self.next(self.alphabet.len())];
                match self.next(3) {
                    0 if at < text.len() => text[at] = byte,
                    1 if at < text.len() => {
                        text.remove(at);
                    }
                    _ => text.insert(at, byte),
                }
            }
            text
        }
    }

    /// A header split by hand names the columns the crate names and starts the rows at the
    /// same line, over 20 000 random edits of the first lines (blank and padded lines before
    /// the header, line ends of each kind, empty names).
    #[test]
    fn a_plain_header_reads_as_the_crate_reads_it() {
        let base = b"\n t , h,u \r\n0,1,2\n".to_vec();
        let mut edits = RandomEdits::new(0x9e37_79b9_7f4a_7c15, b",\n\r \tth;");
        let mut split = 0;
        for _ in 0..20_000 {
            let text = edits.of(&base);
            let Some((names, start)) = super::plain_header(&text, b',') else {
                continue;
            };
            split += 1;
            let show = String::from_utf8_lossy(&text);
            let (crate_names, crate_start) =
                super::crate_header("f.csv", &text, b',').expect("the crate finds it too");
            assert_eq!(names, crate_names, "{show:?}");
            // The crate may stop between the CR and the LF of a CRLF end, or after the empty
            // lines that follow the header: the rows read from either start are the same when
            // only line ends lie between them (the row reader skips empty lines and counts
            // lines from the file's start).
            let (a, b) = (start.min(crate_start), start.max(crate_start));
            assert!(
                text[a..b].iter().all(|&c| c == b'\n' || c == b'\r'),
                "{show:?}: rows start at {start}, the crate's at {crate_start}"
            );
        }
        assert!(
            split > 10_000,
            "only {split} of 20 000 headers split by hand"
        );
    }

    #[test]
    fn crlf_lines_are_numbered_as_an_editor_numbers_them() {
        let e = read("t,h\r\n0,1\r\n\r\n0.1,x\r\n").err().expect("bad");
        assert_eq!(
            e.to_string(),
            "f.csv: line 4, column 'h': 'x' is not a number"
        );
        let e = read("t,h\r0,1\r0.1,x\r").err().expect("bad");
        assert_eq!(
            e.to_string(),
            "f.csv: line 3, column 'h': 'x' is not a number"
        );
    }

    /// A file read in many pieces gives the table, line numbers and first error that one
    /// piece gives: CRLF and LF lines, blank and white-space-only lines, padding and a lone
    /// CR (an old Mac line end) spread over the pieces.
    #[test]
    fn pieces_read_as_one_file_does() {
        let mut text = String::from("t, h ,u\r\n");
        for k in 0..400 {
            let end = match k % 7 {
                0 => "\r\n",
                3 => "\n\n",
                5 => "\r",
                6 => "\n   \t\n",
                _ => "\n",
            };
            text += &format!(
                " {:.3},{},{}{end}",
                k as f64 * 0.01,
                (k as f64).sin(),
                k % 5
            );
        }
        let whole = |t: &str| parse_in_pieces("f.csv", t.as_bytes(), "t", 1, 1);
        let split = |t: &str| parse_in_pieces("f.csv", t.as_bytes(), "t", 7, 64);
        assert!(pieces(text.as_bytes(), 10, 7, 64).len() == 7);
        let (a, b) = (whole(&text).expect("valid"), split(&text).expect("valid"));
        assert_eq!(a.time, b.time);
        assert_eq!(a.columns, b.columns);
        assert_eq!(a.rows, b.rows);
        assert_eq!(a.rows.len(), 400);
        // Errors late in the file, in the last pieces: the first in file order is reported,
        // at its line.
        let bad = text
            .replacen("0.3", "0.3x", 1)
            .replacen(",4\n", ",4,9\n", 1);
        let late = text.replacen("3.50", "3.5y", 1);
        for t in [&bad, &late] {
            let (a, b) = (whole(t).err().expect("bad"), split(t).err().expect("bad"));
            assert_eq!(a.to_string(), b.to_string());
        }
        assert!(whole(&late)
            .err()
            .expect("bad")
            .to_string()
            .contains("'3.5y0'"));
        // A quote anywhere in the rows keeps the file in one piece (a quoted field may hold a
        // line break).
        let quoted = text.replacen(",1\n", ",\"1\"\n", 1);
        let b = split(&quoted).expect("valid");
        assert_eq!((b.time, b.columns, b.rows), (a.time, a.columns, a.rows));
    }
}
