//! The byte mutator: stacks a few random edits on a valid seed (bit flips, interesting bytes,
//! inserts, deletes, duplicated and spliced ranges, truncation, dictionary tokens, numeric
//! edge values as text or as little/big-endian binary). Mutating real seeds keeps most inputs
//! close enough to valid to get past the first check, where the bugs are.

use crate::rng::Rng;

/// Numbers that break arithmetic, written as TOML (or almost-TOML) text.
pub const TEXT_EDGES: &[&str] = &[
    "nan",
    "+nan",
    "-nan",
    "inf",
    "+inf",
    "-inf",
    "0",
    "-0",
    "-0.0",
    "1",
    "-1",
    "1e308",
    "-1e308",
    "1e309",
    "5e-324",
    "1e-320",
    "2147483647",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551615",
    "99999999999999999999",
    "65535",
    "65536",
    "255",
    "256",
    "-255",
    "1000000000",
    "0.5",
    "\"\"",
    "\"x\"",
    "true",
    "false",
    "[]",
    "[1, 2]",
    "{}",
    "1979-05-27T07:32:00Z",
];

/// Edge values as binary numbers.
pub fn binary_edge(rng: &mut Rng) -> ([u8; 8], usize) {
    let f64s = [
        f64::NAN,
        -f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::MAX,
        f64::MIN,
        f64::MIN_POSITIVE,
        5e-324,
        -0.0,
        0.0,
        1.0,
        -1.0,
        1e300,
    ];
    let f32s = [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::MAX,
        f32::MIN,
        f32::MIN_POSITIVE,
        -0.0,
        1e-45,
    ];
    let ints: [u64; 8] = [
        0,
        1,
        u64::MAX,
        i64::MAX as u64,
        i64::MIN as u64,
        u32::MAX as u64,
        0x8000_0000,
        0xFF,
    ];
    let be = rng.one_in(2);
    let (bytes, n) = match rng.below(3) {
        0 => (rng.pick(&f64s).to_bits().to_le_bytes(), 8),
        1 => {
            let mut b = [0; 8];
            b[..4].copy_from_slice(&rng.pick(&f32s).to_bits().to_le_bytes());
            (b, 4)
        }
        _ => (rng.pick(&ints).to_le_bytes(), 4 + 4 * rng.below(2)),
    };
    let mut out = bytes;
    if be {
        out[..n].reverse();
    }
    (out, n)
}

/// What a target adds to the generic mutations.
#[derive(Debug, Clone, Copy, Default)]
pub struct Dictionary {
    /// Tokens worth inserting or overwriting with (sync bytes, keys, brackets).
    pub tokens: &'static [&'static [u8]],
    /// The input is text: numbers are replaced as text, not as binary.
    pub text: bool,
}

/// Applies 1 to 8 stacked mutations to `buf`; `corpus` is spliced from. Inputs never grow
/// beyond `max_len`.
pub fn mutate(
    buf: &mut Vec<u8>,
    corpus: &[Vec<u8>],
    dict: &Dictionary,
    rng: &mut Rng,
    max_len: usize,
) {
    let n = 1 + rng.below(8);
    for _ in 0..n {
        mutate_once(buf, corpus, dict, rng);
    }
    buf.truncate(max_len);
}

fn range(len: usize, rng: &mut Rng) -> (usize, usize) {
    let a = rng.below(len + 1);
    let max = (len - a).min(if rng.one_in(4) { len } else { 16 });
    (a, a + rng.below(max + 1))
}

fn mutate_once(buf: &mut Vec<u8>, corpus: &[Vec<u8>], dict: &Dictionary, rng: &mut Rng) {
    let len = buf.len();
    match rng.below(12) {
        0 if len > 0 => {
            let i = rng.below(len);
            buf[i] ^= 1 << rng.below(8);
        }
        1 if len > 0 => {
            let i = rng.below(len);
            buf[i] = *rng.pick(&[0x00, 0xFF, 0x7F, 0x80, 0x01, 0xFE, b'\n', b'"', b'=', b'.']);
        }
        2 => {
            let at = rng.below(len + 1);
            let k = 1 + rng.below(16);
            let bytes: Vec<u8> = (0..k).map(|_| rng.byte()).collect();
            buf.splice(at..at, bytes);
        }
        3 if len > 0 => {
            let (a, b) = range(len, rng);
            buf.drain(a..b);
        }
        4 if len > 0 => {
            // Duplicate a range somewhere else (repeated frames, repeated keys).
            let (a, b) = range(len, rng);
            let chunk = buf[a..b].to_vec();
            let at = rng.below(len + 1);
            buf.splice(at..at, chunk);
        }
        5 if !corpus.is_empty() => {
            // Splice part of another seed in (insert or overwrite).
            let other = rng.pick(corpus);
            let (a, b) = range(other.len(), rng);
            let at = rng.below(len + 1);
            if rng.one_in(2) {
                buf.splice(at..at, other[a..b].iter().copied());
            } else {
                let end = (at + (b - a)).min(len);
                buf.splice(at..end, other[a..b].iter().copied());
            }
        }
        6 if len > 0 => buf.truncate(rng.below(len)),
        7 | 8 if !dict.tokens.is_empty() => {
            let t = *rng.pick(dict.tokens);
            let at = rng.below(len + 1);
            if rng.one_in(2) {
                buf.splice(at..at, t.iter().copied());
            } else {
                let end = (at + t.len()).min(len);
                buf.splice(at..end, t.iter().copied());
            }
        }
        9 | 10 if dict.text => replace_number_text(buf, rng),
        9 | 10 if len > 0 => {
            let (e, n) = binary_edge(rng);
            let at = rng.below(len);
            let end = (at + n).min(len);
            buf[at..end].copy_from_slice(&e[..end - at]);
        }
        _ if len > 0 => {
            // Arithmetic on one byte (off-by-one lengths and counts).
            let i = rng.below(len);
            let d = 1 + rng.below(4) as u8;
            buf[i] = if rng.one_in(2) {
                buf[i].wrapping_add(d)
            } else {
                buf[i].wrapping_sub(d)
            };
        }
        _ => buf.push(rng.byte()),
    }
}

/// Replaces one number (or, without one, one value after `=`) with an edge value.
fn replace_number_text(buf: &mut Vec<u8>, rng: &mut Rng) {
    let edge = rng.pick(TEXT_EDGES).as_bytes();
    let starts: Vec<usize> = (0..buf.len())
        .filter(|&i| {
            let c = buf[i];
            (c.is_ascii_digit() || c == b'-' || c == b'+')
                && (i == 0
                    || !(buf[i - 1].is_ascii_alphanumeric() || b"_.+-".contains(&buf[i - 1])))
        })
        .collect();
    if starts.is_empty() {
        let at = rng.below(buf.len() + 1);
        buf.splice(at..at, edge.iter().copied());
        return;
    }
    let a = *rng.pick(&starts);
    let mut b = a + 1;
    while b < buf.len() && (buf[b].is_ascii_alphanumeric() || b"._+-".contains(&buf[b])) {
        b += 1;
    }
    buf.splice(a..b, edge.iter().copied());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mutations_change_inputs_deterministically_within_the_length_cap() {
        let seed = b"a = 1.5\nb = [1, 2]\n".to_vec();
        let dict = Dictionary {
            tokens: &[b"[x]"],
            text: true,
        };
        let run = |s: u64| {
            let mut rng = Rng::new(s);
            let mut b = seed.clone();
            mutate(&mut b, std::slice::from_ref(&seed), &dict, &mut rng, 64);
            b
        };
        assert_eq!(run(3), run(3));
        let changed = (0..100).filter(|&s| run(s) != seed).count();
        assert!(changed > 90, "only {changed} of 100 mutated");
        assert!((0..100).all(|s| run(s).len() <= 64));
    }

    #[test]
    fn a_number_is_replaced_by_an_edge_value() {
        let mut rng = Rng::new(1);
        for _ in 0..50 {
            let mut b = b"k = 12.5\n".to_vec();
            replace_number_text(&mut b, &mut rng);
            let s = String::from_utf8(b).unwrap();
            let v = s.trim_start_matches("k = ").trim_end();
            assert!(TEXT_EDGES.contains(&v), "{s:?}");
        }
    }
}
