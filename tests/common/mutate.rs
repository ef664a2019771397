//! Byte-level mutations of a file, for the property tests of the readers (PLY, safetensors,
//! banks, hands, models): flips, inserts, deletions, truncation, duplicated runs, digits
//! overwritten (counts, sizes) and bytes replaced from a set that matters to the format.

use proptest::prelude::*;

/// One edit of a byte string; positions are reduced modulo the length when applied.
#[derive(Debug, Clone)]
pub enum Mutation {
    /// XOR a byte with a non-zero value.
    Flip(usize, u8),
    /// Insert bytes.
    Insert(usize, Vec<u8>),
    /// Delete up to n bytes.
    Delete(usize, usize),
    /// Cut the end off.
    Truncate(usize),
    /// Repeat a run of up to n bytes in place.
    Duplicate(usize, usize),
    /// Overwrite the next ASCII digit with this one.
    Digit(usize, u8),
    /// Overwrite a byte.
    Byte(usize, u8),
}

/// Any mutation; `Byte` draws from `special` (bytes that matter to the format).
pub fn mutation(special: &'static [u8]) -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(p, b)| Mutation::Flip(p, b)),
        (any::<usize>(), prop::collection::vec(any::<u8>(), 1..8))
            .prop_map(|(p, b)| Mutation::Insert(p, b)),
        (any::<usize>(), 1usize..16).prop_map(|(p, n)| Mutation::Delete(p, n)),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), 1usize..64).prop_map(|(p, n)| Mutation::Duplicate(p, n)),
        (any::<usize>(), 0u8..10).prop_map(|(p, d)| Mutation::Digit(p, d)),
        (any::<usize>(), prop::sample::select(special.to_vec()))
            .prop_map(|(p, b)| Mutation::Byte(p, b)),
    ]
}

/// Apply `m` to `bytes`; positions fall in the first `focus` bytes (the header) half of the
/// time.
pub fn apply(bytes: &mut Vec<u8>, m: &Mutation, focus: usize) {
    let len = bytes.len();
    if len == 0 {
        return;
    }
    let at = |p: usize, len: usize| {
        if p.is_multiple_of(2) {
            (p / 2) % focus.clamp(1, len)
        } else {
            (p / 2) % len
        }
    };
    match m {
        Mutation::Flip(p, b) => {
            let i = at(*p, len);
            bytes[i] ^= b | 1;
        }
        Mutation::Insert(p, b) => {
            let i = at(*p, len + 1);
            bytes.splice(i..i, b.iter().copied());
        }
        Mutation::Delete(p, n) => {
            let i = at(*p, len);
            bytes.drain(i..(i + n).min(len));
        }
        Mutation::Truncate(p) => bytes.truncate(p % (len + 1)),
        Mutation::Duplicate(p, n) => {
            let i = at(*p, len);
            let piece: Vec<u8> = bytes[i..(i + n).min(len)].to_vec();
            bytes.splice(i..i, piece);
        }
        Mutation::Digit(p, d) => {
            let i = at(*p, len);
            if let Some(j) = (i..len).chain(0..i).find(|&j| bytes[j].is_ascii_digit()) {
                bytes[j] = b'0' + d;
            }
        }
        Mutation::Byte(p, b) => {
            let i = at(*p, len);
            bytes[i] = *b;
        }
    }
}
