//! Messages a person reads show no Rust `Debug` output: a real UNSAFE
//! (`hand_full`, full throttle) and a real INCONCLUSIVE (`hand_wear`,
//! internal state: CBMC's violation needs a call count the first call at
//! the state does not have) on tests/fixtures/acc-hand, in every output
//! format and in `explain`. States read `v 12.6 m/s (45.4 km/h), ...`.

use crate::common;

use common::*;

/// Up to 80 characters of `text` around byte `i`.
fn near(text: &str, i: usize) -> String {
    let start = text[..i].char_indices().rev().nth(40).map_or(0, |(j, _)| j);
    text[start..].chars().take(80).collect()
}

/// The shapes `{:?}` gives: a list of numbers, `Some(..)`, `Ok(..)`,
/// `Err(..)`, `Vec`, `Name { field: ..`.
fn debug_shape(text: &str) -> Option<String> {
    for needle in ["Some(", "Ok(", "Err(", "Vec<", "Vec[", "None,", "None)"] {
        if let Some(i) = text.find(needle) {
            return Some(near(text, i));
        }
    }
    let mut prev = ' ';
    for (i, ch) in text.char_indices() {
        let rest = &text[i..];
        // `[12.5, 10` : a bracketed list of numbers.
        if let Some(list) = rest.strip_prefix('[') {
            let list = list.trim_start_matches('-');
            let num: String = list
                .chars()
                .take_while(|c| c.is_ascii_digit() || matches!(c, '.' | 'e' | '-'))
                .collect();
            if num.starts_with(|c: char| c.is_ascii_digit()) && list[num.len()..].starts_with(", ")
            {
                return Some(near(text, i));
            }
        }
        // `Violation { state` : a struct.
        if ch.is_ascii_uppercase() && !prev.is_alphanumeric() {
            let word: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric())
                .collect();
            if let Some(field) = rest[word.len()..].strip_prefix(" { ") {
                let name = field.split(':').next().unwrap_or("");
                if field.contains(':')
                    && !name.is_empty()
                    && name.chars().all(|c| c.is_ascii_lowercase() || c == '_')
                {
                    return Some(near(text, i));
                }
            }
        }
        prev = ch;
    }
    None
}

fn assert_readable(outputs: &[(String, String)]) {
    for (what, text) in outputs {
        if let Some(at) = debug_shape(text) {
            panic!("{what} shows Rust Debug output near `{at}`:\n{text}");
        }
    }
}

#[test]
fn the_detector_finds_debug_shapes() {
    assert!(debug_shape("at z = [12.5, 10.0, 30.0]").is_some());
    assert!(debug_shape("found Violation { state: [1.0] }").is_some());
    assert!(debug_shape("status Some(\"x\")").is_some());
    assert!(debug_shape("at v 12.5 m/s (45.0 km/h), h 30.0 m [acc/vhc1]").is_none());
    assert!(debug_shape("[1/2] acc vhc1 car [v_d=30 m/s (108.0 km/h) t_hd=1.8 s]").is_none());
}

#[test]
fn an_unsafe_job_reads_in_words_and_units() {
    let c = hand_crate("hand_full");
    let mut outputs = every_output(&c, &[], 10);
    let last = c.path("target/portcheck/last-results.json");
    let results =
        portcheck::results::Results::from_json(&std::fs::read_to_string(&last).unwrap()).unwrap();
    let out = c.run(&["explain", &results.jobs[0].id()], &[]);
    assert_eq!(out.status.code(), Some(10), "{}", terminal(&out));
    outputs.push(("explain".into(), terminal(&out)));
    assert_readable(&outputs);
    let reason = results.jobs[0].reason.clone().unwrap();
    assert!(
        reason.contains(" m/s (") && reason.contains(" km/h), v_T "),
        "{reason}"
    );
}

#[test]
fn an_inconclusive_job_reads_in_words_and_units() {
    let c = hand_crate("hand_wear");
    let outputs = every_output(&c, &[], 20);
    assert_readable(&outputs);
    let last = c.path("target/portcheck/last-results.json");
    let results =
        portcheck::results::Results::from_json(&std::fs::read_to_string(&last).unwrap()).unwrap();
    let reason = results.jobs[0].reason.clone().unwrap();
    assert!(
        reason.contains(" km/h), v_T "),
        "the reason names the state in units: {reason}"
    );
}
