//! File formats. This module owns everything the crate reads from or writes to disk as data:
//! the HDF5 packing file ([`packing`], specified in `docs/packing-format.md`), which stores one
//! configuration, its potential, its observables and the protocol's metadata; result files
//! of protocol runs ([`results`]) and the records that map protocol results onto them
//! ([`records`]); checkpoints of a protocol's state machine and the checkpointed driver
//! ([`checkpoint`]); atomic replacement of files ([`atomic`]); the text of every CSV
//! written ([`csv_text`]) and of every aligned text table ([`aligned`]); and configurations in other programs' formats: LAMMPS data files
//! ([`lammps`]) and extended XYZ ([`xyz`]), sharing [`text`], converted by [`convert`].

pub mod atomic;
pub mod checkpoint;
pub mod convert;
pub mod imported;
pub mod lammps;
pub mod packing;
pub mod records;
pub mod results;
pub mod text;
pub mod xyz;

pub use packing::{
    read_packing, write_packing, PackingError, PackingErrorKind, PackingFile, ParameterValue, FORMAT_VERSION,
};
pub use results::{read_results, write_results, ResultFile, ResultFileError};

/// Records as CSV text (the `csv` crate, RFC 4180: a field holding a comma, a quote or a line
/// break is quoted, quotes doubled; `\n` ends each record). Every CSV the crate and the command
/// line write goes through here, so each reads back with any CSV reader (`pandas.read_csv`).
pub fn csv_text<R, F>(records: impl IntoIterator<Item = R>) -> String
where
    R: IntoIterator<Item = F>,
    F: AsRef<[u8]>,
{
    let mut w =
        csv::WriterBuilder::new().flexible(true).terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
    for r in records {
        // writing to memory, records of any length (flexible): nothing can fail
        w.write_record(r).expect("CSV into memory");
    }
    let bytes = w.into_inner().expect("CSV into memory");
    String::from_utf8(bytes).expect("CSV of UTF-8 fields")
}

/// An aligned text table (comfy-table, no borders and no rules): the header row, then the rows;
/// columns two spaces apart, right-aligned but for those listed in `left`; no trailing spaces.
pub fn aligned(header: Vec<String>, rows: impl IntoIterator<Item = Vec<String>>, left: &[usize]) -> String {
    use comfy_table::{presets, CellAlignment};
    let mut t = comfy_table::Table::new();
    t.load_preset(presets::NOTHING).set_header(header);
    for r in rows {
        t.add_row(r);
    }
    for (i, c) in t.column_iter_mut().enumerate() {
        c.set_padding((if i == 0 { 0 } else { 2 }, 0));
        c.set_cell_alignment(if left.contains(&i) { CellAlignment::Left } else { CellAlignment::Right });
    }
    t.trim_fmt() + "\n"
}

/// An error and its causes as one line, as the command line and the Python package print it:
/// each cause once (one whose text its parent already holds is left out), each folded by
/// [`one_line`], joined by `: `.
pub fn error_line(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = String::new();
    let mut cause = Some(e);
    while let Some(c) = cause {
        let text = one_line(&c.to_string());
        if !text.is_empty() && !out.contains(&text) {
            if !out.is_empty() {
                out.push_str(": ");
            }
            out.push_str(&text);
        }
        cause = c.source();
    }
    out
}

/// `text` as one line: its lines trimmed and joined by `; ` (an HDF5 error stack is several),
/// each `: `-separated part once (a driver that repeats its cause says it once), a trailing
/// ` at line N` of a server's own source file dropped.
pub fn one_line(text: &str) -> String {
    let mut joined = String::new();
    for line in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
        // a line that goes on a sentence (HDF5 puts a line break after a time stamp) joins it
        if !joined.is_empty() && !line.starts_with([',', ')', ';', '.']) {
            joined.push_str("; ");
        }
        joined.push_str(line);
    }
    let mut parts: Vec<&str> = Vec::new();
    for part in joined.split(": ") {
        let part = strip_source_line(part.trim());
        if !part.is_empty() && !parts.contains(&part) {
            parts.push(part);
        }
    }
    parts.join(": ")
}

/// `part` without a trailing ` at line N` (PostgreSQL's source line of an error, no help to a
/// user).
fn strip_source_line(part: &str) -> &str {
    match part.rsplit_once(" at line ") {
        Some((head, n)) if !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) => head,
        _ => part,
    }
}

#[cfg(test)]
mod tests {
    use super::{csv_text, one_line};

    #[test]
    fn csv_fields_with_commas_quotes_and_line_breaks_round_trip() {
        let fields = ["plain", "a,b", "say \"hi\"", "two\nlines", "", "ω^1/2"];
        let text = csv_text([["h1", "h2", "h3", "h4", "h5", "h6"], fields]);
        assert_eq!(text.lines().next(), Some("h1,h2,h3,h4,h5,h6"));
        assert!(text.contains("plain,\"a,b\",\"say \"\"hi\"\"\",\"two\nlines\",,ω^1/2\n"), "{text}");
        let mut r = csv::Reader::from_reader(text.as_bytes());
        let back: Vec<String> = r.records().next().unwrap().unwrap().iter().map(str::to_string).collect();
        assert_eq!(back, fields);
    }

    #[test]
    fn messages_are_folded_into_one_line_each_part_once() {
        assert_eq!(
            one_line("opening j.db: database: file is not a database: file is not a database"),
            "opening j.db: database: file is not a database"
        );
        assert_eq!(
            one_line(
                "H5Fcreate(): unable to create file: file write failed: time = Sun Dec 20 15:46:01 2026\n, errno = 28"
            ),
            "H5Fcreate(): unable to create file: file write failed: time = Sun Dec 20 15:46:01 2026, errno = 28"
        );
        assert_eq!(
            one_line(
                "cannot connect to PostgreSQL: error returned from database: role \"u\" does not exist at line 334"
            ),
            "cannot connect to PostgreSQL: error returned from database: role \"u\" does not exist"
        );
        assert_eq!(one_line("the line 7 is kept at line x"), "the line 7 is kept at line x");
    }
}
