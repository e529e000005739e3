//! Token splitting, token interning and n-gram counting shared by the metrics.
//!
//! BLEU and CIDEr-D split a tokenized caption with Python's `str.split()` (any Unicode
//! whitespace), ROUGE-L with `str.split(" ")`; both are reproduced here exactly.
//! Tokens are interned to `u32` ids (from 1; 0 pads) and an n-gram of up to four ids is
//! packed into one [`NGram`] key, so counting and comparing n-grams never touches strings.

use rustc_hash::FxHashMap;

/// Longest n-gram any metric here uses.
pub const MAX_N: usize = 4;

/// Up to four token ids packed into one integer; the first id is in the low 32 bits.
///
/// Four `u32`s rather than a `u128`: with 4-byte alignment an (n-gram, count) pair takes
/// 20 bytes instead of 32, and the corpus' millions of them are read several times.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub struct NGram([u32; MAX_N]);

impl NGram {
    /// The token ids of the n-gram (its order many).
    pub fn ids(&self) -> &[u32] {
        &self.0[..order(*self)]
    }
}

impl std::hash::Hash for NGram {
    #[inline]
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        let [a, b, c, d] = self.0;
        state.write_u64(a as u64 | (b as u64) << 32);
        state.write_u64(c as u64 | (d as u64) << 32);
    }
}

/// Whether Python's `str.isspace()` is true for `c` (what `str.split()` splits on).
#[inline]
pub fn is_python_space(c: char) -> bool {
    matches!(
        c,
        '\t' | '\n' | '\x0b' | '\x0c' | '\r' | '\x1c'..='\x1f' | ' ' | '\u{85}' | '\u{a0}'
            | '\u{1680}' | '\u{2000}'..='\u{200a}' | '\u{2028}' | '\u{2029}' | '\u{202f}'
            | '\u{205f}' | '\u{3000}'
    )
}

/// Python's `s.split()`.
pub fn split_python(s: &str) -> PythonSplit<'_> {
    PythonSplit { s, pos: 0 }
}

/// Iterator of [`split_python`]: scans bytes, decoding only the few multi-byte
/// sequences that are Python whitespace (this is the hottest loop of interning).
pub struct PythonSplit<'a> {
    s: &'a str,
    pos: usize,
}

/// Byte length of the Python whitespace character starting at `b[i]`, or 0.
#[inline]
fn space_len_at(b: &[u8], i: usize) -> usize {
    let at = |k: usize| b.get(i + k).copied().unwrap_or(0);
    match b[i] {
        b'\t'..=b'\r' | 0x1c..=0x1f | b' ' => 1,
        0xc2 if matches!(at(1), 0x85 | 0xa0) => 2,
        0xe1 if at(1) == 0x9a && at(2) == 0x80 => 3, // U+1680
        0xe2 if at(1) == 0x80 && matches!(at(2), 0x80..=0x8a | 0xa8 | 0xa9 | 0xaf) => 3,
        0xe2 if at(1) == 0x81 && at(2) == 0x9f => 3, // U+205F
        0xe3 if at(1) == 0x80 && at(2) == 0x80 => 3, // U+3000
        _ => 0,
    }
}

impl<'a> Iterator for PythonSplit<'a> {
    type Item = &'a str;

    fn next(&mut self) -> Option<&'a str> {
        let b = self.s.as_bytes();
        while self.pos < b.len() {
            match space_len_at(b, self.pos) {
                0 => break,
                w => self.pos += w,
            }
        }
        if self.pos >= b.len() {
            return None;
        }
        let start = self.pos;
        // Continuation bytes never look like a space's first byte, so stepping by bytes
        // stops only on character boundaries.
        while self.pos < b.len() && space_len_at(b, self.pos) == 0 {
            self.pos += 1;
        }
        Some(&self.s[start..self.pos])
    }
}

/// Interned ids of a corpus' tokens. Built once, then shared read-only across threads.
#[derive(Default, Debug, Clone)]
pub struct Vocab {
    ids: FxHashMap<Box<str>, u32>,
}

impl Vocab {
    pub fn new() -> Self {
        Self::default()
    }

    /// Id of `token`, adding it if new.
    pub fn intern(&mut self, token: &str) -> u32 {
        if let Some(&id) = self.ids.get(token) {
            return id;
        }
        let id = self.ids.len() as u32 + 1;
        self.ids.insert(token.into(), id);
        id
    }

    /// Id of `token` if the vocabulary has it.
    pub fn get(&self, token: &str) -> Option<u32> {
        self.ids.get(token).copied()
    }

    pub fn len(&self) -> usize {
        self.ids.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Ids of every caption's `str.split()` tokens, interning new ones: the same ids as
    /// interning the captions one after the other, computed in parallel.
    pub fn intern_all(&mut self, captions: &[&str]) -> Vec<Vec<u32>> {
        use rayon::prelude::*;
        const CHUNK: usize = 4096;
        // Each chunk interns into a vocabulary of its own...
        let chunks: Vec<(Vec<&str>, Vec<Vec<u32>>)> = captions
            .par_chunks(CHUNK)
            .map(|chunk| {
                let mut local: FxHashMap<&str, u32> = FxHashMap::default();
                let mut tokens: Vec<&str> = Vec::new();
                let ids = chunk
                    .iter()
                    .map(|c| {
                        split_python(c)
                            .map(|t| {
                                *local.entry(t).or_insert_with(|| {
                                    tokens.push(t);
                                    tokens.len() as u32 - 1
                                })
                            })
                            .collect()
                    })
                    .collect();
                (tokens, ids)
            })
            .collect();
        // ...then, in chunk order, local ids become global ones.
        let maps: Vec<Vec<u32>> = chunks
            .iter()
            .map(|(tokens, _)| tokens.iter().map(|t| self.intern(t)).collect())
            .collect();
        chunks
            .into_par_iter()
            .zip(maps.par_iter())
            .flat_map_iter(|((_, ids), map)| {
                ids.into_iter().map(move |caption: Vec<u32>| {
                    caption
                        .into_iter()
                        .map(|local| map[local as usize])
                        .collect()
                })
            })
            .collect()
    }

    /// Every token with its id, in no particular order.
    pub fn tokens(&self) -> impl Iterator<Item = (&str, u32)> {
        self.ids.iter().map(|(t, &id)| (&**t, id))
    }

    /// Ids of a caption's `str.split()` tokens, interning new ones.
    pub fn intern_caption(&mut self, caption: &str) -> Vec<u32> {
        let mut ids = Vec::with_capacity(caption.len() / 4 + 1);
        ids.extend(split_python(caption).map(|t| self.intern(t)));
        ids
    }

    /// Ids of a caption's tokens without changing the vocabulary: a token it lacks gets an
    /// id above every vocabulary id, the same one for each repetition within the caption.
    pub fn lookup_caption(&self, caption: &str) -> Vec<u32> {
        // A map, not a list: a hostile caption can hold a million unknown tokens.
        let mut unknown: FxHashMap<&str, u32> = FxHashMap::default();
        let first_unknown = self.ids.len() as u32 + 1;
        split_python(caption)
            .map(|t| self.get(t).unwrap_or_else(|| {
                let next = first_unknown + unknown.len() as u32;
                *unknown.entry(t).or_insert(next)
            }))
            .collect()
    }
}

/// Pack `ids` (1 to 4 of them) into an n-gram key.
#[inline]
pub fn pack(ids: &[u32]) -> NGram {
    debug_assert!(!ids.is_empty() && ids.len() <= MAX_N);
    let mut key = [0u32; MAX_N];
    key[..ids.len()].copy_from_slice(ids);
    NGram(key)
}

/// The order (1..=4) of a packed n-gram (token ids are never 0).
#[inline]
pub fn order(ngram: NGram) -> usize {
    ngram.0.iter().rposition(|&id| id != 0).map_or(0, |i| i + 1)
}

/// Distinct n-grams of one sentence with their counts.
///
/// `by_first_occurrence` lists them for n = 1..=max_n, within each n in the order of their
/// first occurrence: the order in which the official scorers' `dict`s iterate, which
/// decides the order of their floating-point sums.
#[derive(Debug, Clone, Default)]
pub struct NGramCounts {
    pub by_first_occurrence: Vec<(NGram, u32)>,
    /// Where each order starts in `by_first_occurrence` (`starts[n-1]..starts[n]`).
    pub starts: [usize; MAX_N + 1],
}

impl NGramCounts {
    pub fn new(ids: &[u32], max_n: usize) -> Self {
        let mut out: Vec<(NGram, u32)> = Vec::with_capacity(ids.len() * max_n);
        let mut starts = [0usize; MAX_N + 1];
        // Captions are short: a linear scan of this order's distinct n-grams beats hashing.
        // Long inputs fall back to an index.
        const LINEAR_LIMIT: usize = 48;
        let mut index: FxHashMap<NGram, usize> = FxHashMap::default();
        for n in 1..=max_n {
            let first = out.len();
            starts[n - 1] = first;
            let linear = ids.len() < LINEAR_LIMIT;
            index.clear();
            for w in ids.windows(n) {
                let key = pack(w);
                let found = if linear {
                    out[first..]
                        .iter()
                        .position(|&(k, _)| k == key)
                        .map(|i| first + i)
                } else {
                    index.get(&key).copied()
                };
                match found {
                    Some(i) => out[i].1 += 1,
                    None => {
                        if !linear {
                            index.insert(key, out.len());
                        }
                        out.push((key, 1));
                    }
                }
            }
        }
        starts[max_n..].fill(out.len());
        Self {
            by_first_occurrence: out,
            starts,
        }
    }

    /// Number of tokens of the sentence (the sum of its unigram counts).
    pub fn num_tokens(&self) -> usize {
        self.of_order(1).iter().map(|&(_, c)| c as usize).sum()
    }

    /// The n-grams of order `n` (1-based) in first-occurrence order.
    pub fn of_order(&self, n: usize) -> &[(NGram, u32)] {
        &self.by_first_occurrence[self.starts[n - 1]..self.starts[n]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn python_split_treats_nbsp_as_space_but_not_zero_width_space() {
        let got: Vec<&str> = split_python(" a\u{a0}b\u{200b}c  d ").collect();
        assert_eq!(got, ["a", "b\u{200b}c", "d"]);
    }

    #[test]
    fn python_split_agrees_with_char_classification_on_every_code_point() {
        for c in (0..0x11000u32).filter_map(char::from_u32) {
            let s = format!("x{c}y");
            let want: Vec<&str> = s.split(is_python_space).filter(|t| !t.is_empty()).collect();
            assert_eq!(
                split_python(&s).collect::<Vec<_>>(),
                want,
                "U+{:04X}",
                c as u32
            );
        }
    }

    #[test]
    fn pack_and_order_round_trip() {
        assert_eq!(order(pack(&[7])), 1);
        assert_eq!(order(pack(&[7, 1, 2])), 3);
        assert_eq!(order(pack(&[u32::MAX, 1, 2, 9])), 4);
    }

    #[test]
    fn counts_keep_first_occurrence_order() {
        let mut v = Vocab::new();
        let ids = v.intern_caption("b a b a c");
        let counts = NGramCounts::new(&ids, 2);
        let unigrams: Vec<(u32, u32)> = counts
            .of_order(1)
            .iter()
            .map(|&(k, c)| (k.0[0], c))
            .collect();
        assert_eq!(unigrams, [(1, 2), (2, 2), (3, 1)]);
        let bigrams: Vec<u32> = counts.of_order(2).iter().map(|&(_, c)| c).collect();
        assert_eq!(bigrams, [2, 1, 1]); // "b a" twice, then "a b", "a c"
    }

    #[test]
    fn parallel_interning_gives_the_sequential_ids() {
        let captions: Vec<String> = (0..10_000)
            .map(|i| format!("w{} common w{} x", i % 97, i % 13))
            .collect();
        let refs: Vec<&str> = captions.iter().map(String::as_str).collect();
        let mut sequential = Vocab::new();
        let want: Vec<Vec<u32>> = refs.iter().map(|c| sequential.intern_caption(c)).collect();
        let mut parallel = Vocab::new();
        assert_eq!(parallel.intern_all(&refs), want);
        assert_eq!(parallel.len(), sequential.len());
    }

    #[test]
    fn unknown_tokens_get_stable_fresh_ids() {
        let mut v = Vocab::new();
        v.intern_caption("a dog");
        let ids = v.lookup_caption("a cat cat bird");
        assert_eq!(ids, [1, 3, 3, 4]);
    }
}
