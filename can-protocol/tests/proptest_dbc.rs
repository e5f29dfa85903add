//! Loading arbitrary text must never panic: random strings, and random mutations
//! of the shipped DBC (characters, lines and numbers).

use can_protocol::{Database, DbcLoadError, TVC_BENCH_DBC};
use proptest::prelude::*;

/// Numbers that sit on the edges of what the loader checks.
const EDGE_NUMBERS: &[&str] = &[
    "0",
    "1",
    "7",
    "8",
    "9",
    "15",
    "16",
    "63",
    "64",
    "65",
    "255",
    "511",
    "512",
    "2047",
    "2048",
    "65535",
    "65536",
    "65792",
    "2147483647",
    "2147483648",
    "2684354559",
    "2684354560",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "99999999999999999999999",
    "-1",
    "-9223372036854775808",
    "0.5",
    "-0.001",
    "1e308",
    "1e400",
    "",
    "+",
    ".",
    "e",
];

#[derive(Clone, Debug)]
enum Mutation {
    /// Replace the character at a position.
    Replace(prop::sample::Index, char),
    /// Insert a character.
    Insert(prop::sample::Index, char),
    /// Delete a run of characters.
    Delete(prop::sample::Index, usize),
    /// Duplicate a line (e.g. a message or a signal).
    DuplicateLine(prop::sample::Index),
    /// Replace the n-th number in the text with an edge number.
    Number(prop::sample::Index, prop::sample::Index),
}

/// Characters that matter to the DBC grammar, plus some that do not.
fn dbc_char() -> impl Strategy<Value = char> {
    prop_oneof![
        prop::sample::select(" \t\n\r:|@+-()[],;\"0123456789_ABCMSGOB".chars().collect::<Vec<_>>()),
        any::<char>(),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<prop::sample::Index>(), dbc_char()).prop_map(|(i, c)| Mutation::Replace(i, c)),
        (any::<prop::sample::Index>(), dbc_char()).prop_map(|(i, c)| Mutation::Insert(i, c)),
        (any::<prop::sample::Index>(), 1usize..40).prop_map(|(i, n)| Mutation::Delete(i, n)),
        any::<prop::sample::Index>().prop_map(Mutation::DuplicateLine),
        (any::<prop::sample::Index>(), any::<prop::sample::Index>()).prop_map(|(i, n)| Mutation::Number(i, n)),
    ]
}

/// Byte offset of the `index`-th char boundary.
fn char_offset(text: &str, index: prop::sample::Index) -> usize {
    let boundaries: Vec<usize> = text.char_indices().map(|(i, _)| i).chain([text.len()]).collect();
    boundaries[index.index(boundaries.len())]
}

fn apply(text: &mut String, m: &Mutation) {
    match m {
        Mutation::Replace(i, c) => {
            let at = char_offset(text, *i);
            if let Some(old) = text[at..].chars().next() {
                text.replace_range(at..at + old.len_utf8(), c.encode_utf8(&mut [0; 4]));
            }
        }
        Mutation::Insert(i, c) => {
            let at = char_offset(text, *i);
            text.insert(at, *c);
        }
        Mutation::Delete(i, n) => {
            let at = char_offset(text, *i);
            let end = text[at..].char_indices().nth(*n).map_or(text.len(), |(k, _)| at + k);
            text.replace_range(at..end, "");
        }
        Mutation::DuplicateLine(i) => {
            let lines: Vec<&str> = text.lines().collect();
            if !lines.is_empty() {
                let k = i.index(lines.len());
                let mut out: Vec<&str> = lines[..=k].to_vec();
                out.extend_from_slice(&lines[k..]);
                *text = out.join("\n");
            }
        }
        Mutation::Number(n, e) => {
            let numbers: Vec<(usize, usize)> = number_spans(text);
            if !numbers.is_empty() {
                let (a, b) = numbers[n.index(numbers.len())];
                text.replace_range(a..b, EDGE_NUMBERS[e.index(EDGE_NUMBERS.len())]);
            }
        }
    }
}

/// Byte spans of the runs of ASCII digits in `text`.
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let bytes = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i].is_ascii_digit() {
            let start = i;
            while i < bytes.len() && bytes[i].is_ascii_digit() {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

/// Load, and check that whatever comes back is self-consistent.
fn load_checked(text: &str) -> Result<(), TestCaseError> {
    match Database::from_dbc_str(text) {
        Ok(db) => {
            for m in &db.messages {
                // Every loaded message can make a frame, and its codec works on it.
                let mut frame = m.new_frame();
                let values = vec![1.0; m.signals.len()];
                m.encode(&values, &mut frame);
                let mut out = vec![0.0; m.signals.len()];
                m.decode(&frame, &mut out);
                let mut sender = can_protocol::E2eSender::default();
                sender.seal(m, &mut frame);
                prop_assert_eq!(can_protocol::E2eReceiver::new(2).check(m, &frame), Ok(()));
            }
        }
        Err(DbcLoadError::Syntax(message)) => prop_assert!(!message.is_empty()),
        Err(DbcLoadError::Invalid { reason, .. }) => prop_assert!(!reason.is_empty()),
        Err(e @ DbcLoadError::Io { .. }) => prop_assert!(false, "unexpected {e}"),
    }
    Ok(())
}

/// `default` cases, or `PROPTEST_CASES` when set (for longer runs); an explicit
/// `cases` in the config would otherwise override the variable.
fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: cases(1000),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_text_never_panics(text in any::<String>()) {
        load_checked(&text)?;
    }

    #[test]
    fn random_dbc_like_text_never_panics(
        text in prop::collection::vec(dbc_char(), 0..200).prop_map(|c| c.into_iter().collect::<String>()),
    ) {
        load_checked(&text)?;
        load_checked(&format!("BO_ 1 M: 8 A\n SG_ {text}"))?;
    }

    #[test]
    fn mutated_shipped_dbc_never_panics(mutations in prop::collection::vec(mutation(), 1..6)) {
        let mut text = TVC_BENCH_DBC.to_string();
        for m in &mutations {
            apply(&mut text, m);
        }
        load_checked(&text)?;
    }
}

#[test]
fn number_mutations_reach_validation() {
    // Sanity check of the mutator: some edge numbers give Invalid, not only Syntax.
    let spans = number_spans(TVC_BENCH_DBC);
    let mut invalid = 0;
    for &(a, b) in &spans {
        for edge in ["65", "4294967296", "2048", "0"] {
            let mut text = TVC_BENCH_DBC.to_string();
            text.replace_range(a..b, edge);
            if matches!(Database::from_dbc_str(&text), Err(DbcLoadError::Invalid { .. })) {
                invalid += 1;
            }
        }
    }
    assert!(invalid > 20, "only {invalid} mutations reached validation");
}
