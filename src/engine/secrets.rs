//! Passwords in database URLs: the one place that finds them, so every message, log line and
//! rendered script hides them the same way.
//!
//! A PostgreSQL URL carries a password in two places: the user information
//! (`postgres://user:secret@host/db`, the secret possibly percent-encoded, possibly holding an
//! unencoded `@`) and the query (`?password=secret`, the key possibly percent-encoded, as
//! `?pass%77ord=`, which the driver decodes to `password`). [`secret_spans`] finds both;
//! [`redact`] replaces each by `***`, [`has_password`] says whether there is any. The reading is
//! conservative: the user information ends at the *last* `@` after the scheme and its password
//! starts at the first `:`, so a password holding `@`, `/`, `?` or `#` is hidden whole (hiding too
//! much of a malformed URL is harmless, too little is not); any query key whose decoded name
//! contains `password` (in any case) is a secret.

use percent_encoding::percent_decode_str;
use std::ops::Range;

/// What replaces each secret.
pub const MASK: &str = "***";

/// Byte ranges of `url` that are secrets (non-empty, in order, disjoint).
pub fn secret_spans(url: &str) -> Vec<Range<usize>> {
    let mut spans = Vec::new();
    let Some(scheme_end) = url.find("://") else { return spans };
    let start = scheme_end + 3;
    let rest = &url[start..];
    // user information: up to the last `@`; its password after the first `:`
    if let Some(at) = rest.rfind('@') {
        if let Some(colon) = rest[..at].find(':') {
            if colon + 1 < at {
                spans.push(start + colon + 1..start + at);
            }
        }
    }
    // query: the first `?` outside the user information's password
    let in_password = |i: usize| spans.first().is_some_and(|s: &Range<usize>| s.contains(&i));
    let Some(q) = url.bytes().enumerate().skip(start).find(|&(i, b)| b == b'?' && !in_password(i)).map(|(i, _)| i)
    else {
        return spans;
    };
    let end = url[q..].find('#').map_or(url.len(), |f| q + f);
    let mut pos = q + 1;
    while pos <= end {
        let next = url[pos..end].find('&').map_or(end, |a| pos + a);
        let pair = &url[pos..next];
        if let Some(eq) = pair.find('=') {
            let key = percent_decode_str(&pair[..eq].replace('+', " ")).decode_utf8_lossy().to_lowercase();
            if key.contains("password") && eq + 1 < pair.len() {
                spans.push(pos + eq + 1..next);
            }
        }
        pos = next + 1;
    }
    spans
}

/// `url` with every secret replaced by `***`: `postgres://alice:p@ss@host/db?password=x` →
/// `postgres://alice:***@host/db?password=***`. Text without `://` is returned as it is.
pub fn redact(url: &str) -> String {
    let mut out = String::with_capacity(url.len());
    let mut last = 0;
    for s in secret_spans(url) {
        out.push_str(&url[last..s.start]);
        out.push_str(MASK);
        last = s.end;
    }
    out.push_str(&url[last..]);
    out
}

/// Whether `url` holds a password (in its user information or its query).
pub fn has_password(url: &str) -> bool {
    !secret_spans(url).is_empty()
}

/// `text` (say a driver's error message about `url`) with each secret of `url` hidden, as
/// written and percent-decoded.
pub fn scrub(text: &str, url: &str) -> String {
    let mut out = text.to_string();
    for s in secret_spans(url) {
        let raw = &url[s];
        let decoded = percent_decode_str(raw).decode_utf8_lossy().into_owned();
        for secret in [raw, decoded.as_str()] {
            if !secret.is_empty() {
                out = out.replace(secret, MASK);
            }
        }
    }
    // the URL itself may be quoted in the message
    out.replace(url, &redact(url))
}

/// Keywords of a libpq `key=value` connection string (PostgreSQL's documentation,
/// "Parameter Key Words"), the ones a user would write first.
const LIBPQ_KEYWORDS: [&str; 18] = [
    "host",
    "hostaddr",
    "port",
    "dbname",
    "user",
    "password",
    "passfile",
    "sslmode",
    "sslcert",
    "sslkey",
    "sslrootcert",
    "application_name",
    "connect_timeout",
    "options",
    "service",
    "target_session_attrs",
    "krbsrvname",
    "gssencmode",
];

/// Why a `--db` value is refused, or `None` when it is a location jamrheo reads: a
/// `postgres://` or `postgresql://` URL, `sqlite://PATH`, or a plain SQLite file path. Refused,
/// because taking them for a file path would echo their password and create a file whose name
/// holds it: a libpq `key=value` string (`host=h user=u password=…`), a mistyped or
/// wrongly-cased scheme (`PostgreSQL://`, `postgres:/`, `postgres:`, `pg://`, any other
/// `scheme://`), and a URL without its scheme (`user:secret@host/db`). The message never
/// shows the value, only what was recognised (a scheme is a run of letters, digits and `+.-`,
/// no secret).
pub fn misread_location(db: &str) -> Option<String> {
    const HOW: &str = "write a PostgreSQL URL as postgres://USER@HOST[:PORT]/DATABASE (the password in PGPASSWORD \
                       or ~/.pgpass), or an SQLite file path; the value is not shown, as it may hold a password";
    if db.starts_with("postgres://") || db.starts_with("postgresql://") || db.starts_with("sqlite://") {
        return None;
    }
    let words: Vec<&str> = db.split_whitespace().collect();
    let libpq = words.iter().any(|w| {
        w.split_once('=').is_some_and(|(k, _)| LIBPQ_KEYWORDS.contains(&k.trim().to_ascii_lowercase().as_str()))
    });
    if libpq || db.to_ascii_lowercase().contains("password=") {
        return Some(format!("--db (or JAMRHEO_DB): a libpq key=value connection string is not accepted; {HOW}"));
    }
    // `scheme:` at the start (RFC 3986: a letter, then letters, digits, `+`, `-`, `.`)
    let scheme_end = db
        .char_indices()
        .find(|&(i, c)| !(c.is_ascii_alphabetic() || (i > 0 && (c.is_ascii_digit() || "+-.".contains(c)))))
        .filter(|&(i, c)| i > 0 && c == ':')
        .map(|(i, _)| i);
    if let Some(end) = scheme_end {
        let scheme = &db[..end];
        let lower = scheme.to_ascii_lowercase();
        let postgres_like = lower.starts_with("postgres") || lower.starts_with("pg") || lower == "psql";
        if postgres_like || lower == "sqlite" || db[end..].starts_with("://") {
            return Some(format!(
                "--db (or JAMRHEO_DB): `{scheme}:…` is not a scheme jamrheo reads (postgres:// or postgresql://, \
                 in lower case, with two slashes); {HOW}"
            ));
        }
    }
    // `user:secret@host…` without a scheme
    if let Some(at) = db.rfind('@') {
        if db[..at].contains(':') && !db[..at].contains('/') {
            return Some(format!(
                "--db (or JAMRHEO_DB): this looks like a URL without its scheme (user:…@host); {HOW}"
            ));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_url_form_is_redacted() {
        for (url, want) in [
            ("postgres://u:pw@h:5432/db", "postgres://u:***@h:5432/db"),
            ("postgres://alice:p@ssw0rd@host/db", "postgres://alice:***@host/db"),
            ("postgres://alice:p%40ss%3Aw@host/db", "postgres://alice:***@host/db"),
            ("postgres://alice:p/ss?w#rd@host/db", "postgres://alice:***@host/db"),
            ("postgres://host/db?password=secret", "postgres://host/db?password=***"),
            (
                "postgres://host/db?sslmode=require&password=s%26t&application_name=x",
                "postgres://host/db?sslmode=require&password=***&application_name=x",
            ),
            ("postgres://host/db?pass%77ord=secret", "postgres://host/db?pass%77ord=***"),
            ("postgresql://h/db?PASSWORD=x#frag", "postgresql://h/db?PASSWORD=***#frag"),
            ("postgres://u:a?b@h/db?password=c", "postgres://u:***@h/db?password=***"),
            ("postgres://h/db?application_name=a@b&password=x", "postgres://h/db?application_name=a@b&password=***"),
        ] {
            assert_eq!(redact(url), want, "{url}");
            assert!(has_password(url), "{url}");
            assert!(!redact(url).contains("secret") && !redact(url).contains("ssw0rd"));
        }
        for url in [
            "postgres://u@h/db",
            "postgresql:///db?host=/tmp",
            "postgres://u:@h/db",
            "postgres://h/db?password=",
            "postgres://h/db?sslmode=disable",
            "jobs.db",
        ] {
            assert_eq!(redact(url), url);
            assert!(!has_password(url), "{url}");
        }
    }

    #[test]
    fn messages_of_the_database_driver_are_scrubbed() {
        let url = "postgres://alice:p%40ss@host/db";
        let m = scrub("password authentication failed for p@ss at postgres://alice:p%40ss@host/db", url);
        assert_eq!(m, "password authentication failed for *** at postgres://alice:***@host/db");
    }

    #[test]
    fn libpq_strings_and_misspelt_schemes_are_refused_without_their_password() {
        for db in [
            "host=db.example.org user=alice password=hunter2 dbname=jobs",
            "dbname=jobs password=hunter2",
            "HOST=h PASSWORD=hunter2",
            "PostgreSQL://alice:hunter2@h/db",
            "POSTGRES://alice:hunter2@h/db",
            "postgres:/alice:hunter2@h/db",
            "postgres:alice:hunter2@h/db",
            "postgresql:/alice:hunter2@h/db",
            "postgress://alice:hunter2@h/db",
            "pg://alice:hunter2@h/db",
            "mysql://alice:hunter2@h/db",
            "SQLite://jobs.db?password=hunter2",
            "alice:hunter2@h/db",
            "jobs.db?password=hunter2",
        ] {
            let m = misread_location(db).unwrap_or_else(|| panic!("{db:?} accepted"));
            assert!(!m.contains("hunter2") && !m.contains("alice"), "{m}");
            assert!(m.starts_with("--db (or JAMRHEO_DB): ") && m.contains("postgres://USER@HOST"), "{m}");
        }
        for db in [
            "jobs.db",
            "./runs/jobs.db",
            "/scratch/a b/jobs.db",
            "sqlite://jobs.db",
            "postgres://alice:hunter2@h/db",
            "postgresql:///db?host=/tmp",
            "run-2026-01-01.db",
            "data/x@y.db",
        ] {
            assert_eq!(misread_location(db), None, "{db:?}");
        }
    }
}
