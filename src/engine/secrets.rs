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
    fn driver_messages_are_scrubbed() {
        let url = "postgres://alice:p%40ss@host/db";
        let m = scrub("password authentication failed for p@ss at postgres://alice:p%40ss@host/db", url);
        assert_eq!(m, "password authentication failed for *** at postgres://alice:***@host/db");
    }
}
