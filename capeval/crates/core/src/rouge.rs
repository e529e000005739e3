//! ROUGE-L (Lin 2004) as pycocoevalcap computes it: LCS-based F-measure with beta = 1.2,
//! precision and recall each maximised over the references independently.
//!
//! Tokens come from `str.split(" ")`, so an empty caption is one empty token and the
//! U+00A0 that joins some PTB tokens does not split them.

use crate::numeric::c_pow;

/// The official beta.
pub const BETA: f64 = 1.2;

/// Length of the longest common subsequence of two token sequences.
pub fn lcs_len<T: PartialEq>(a: &[T], b: &[T]) -> usize {
    let (long, short) = if a.len() >= b.len() { (a, b) } else { (b, a) };
    // One DP row over the shorter sequence.
    let mut row = vec![0usize; short.len() + 1];
    for x in long {
        let mut diagonal = 0;
        for (j, y) in short.iter().enumerate() {
            let above = row[j + 1];
            row[j + 1] = if x == y {
                diagonal + 1
            } else {
                above.max(row[j])
            };
            diagonal = above;
        }
    }
    row[short.len()]
}

/// ROUGE-L of one tokenized hypothesis against its tokenized references.
pub fn score(hyp: &str, refs: &[&str]) -> f64 {
    let hyp_tokens: Vec<&str> = hyp.split(' ').collect();
    let ref_tokens: Vec<Vec<&str>> = refs.iter().map(|r| r.split(' ').collect()).collect();
    score_tokens(&hyp_tokens, &ref_tokens)
}

/// ROUGE-L on token sequences (strings from `split(" ")`, or ids of such tokens).
pub fn score_tokens<T: PartialEq, R: AsRef<[T]>>(hyp: &[T], refs: &[R]) -> f64 {
    assert!(!refs.is_empty(), "ROUGE-L needs at least one reference");
    let mut best_precision = 0.0f64;
    let mut best_recall = 0.0f64;
    for r in refs {
        let r = r.as_ref();
        let lcs = lcs_len(r, hyp) as f64;
        best_precision = best_precision.max(lcs / hyp.len() as f64);
        best_recall = best_recall.max(lcs / r.len() as f64);
    }
    f_measure(best_precision, best_recall)
}

/// Whether `split(" ")` and `split()` give the same tokens, so that the token ids of
/// the other metrics can stand in for ROUGE-L's tokens.
pub fn splits_alike(caption: &str) -> bool {
    let b = caption.as_bytes();
    let (Some(&first), Some(&last)) = (b.first(), b.last()) else {
        return false;
    };
    let other_space = |&c: &u8| matches!(c, b'\t'..=b'\r' | 0x1c..=0x1f) || c >= 0x80;
    if first == b' ' || last == b' ' || b.windows(2).any(|w| w == b"  ") {
        return false;
    }
    // Non-ASCII text needs the full check (U+00A0 and friends are whitespace to split()).
    !b.iter().any(other_space)
        || !caption
            .chars()
            .any(|c| c != ' ' && crate::corpus::is_python_space(c))
}

/// The official F-measure, with its exact order of operations.
pub fn f_measure(precision: f64, recall: f64) -> f64 {
    if precision != 0.0 && recall != 0.0 {
        let beta2 = c_pow(BETA, 2.0); // `beta**2` in Python, the C library's pow
        ((1.0 + beta2) * precision * recall) / (recall + beta2 * precision)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_alike_only_when_both_splits_agree() {
        assert!(splits_alike("a dog runs") && splits_alike("café au lait"));
        for bad in ["", " a", "a ", "a  b", "a\tb", "3\u{a0}1/2", "a\u{3000}b"] {
            assert!(!splits_alike(bad), "{bad:?}");
        }
    }

    #[test]
    fn lcs_of_known_pairs() {
        let a: Vec<char> = "ABCBDAB".chars().collect();
        let b: Vec<char> = "BDCABA".chars().collect();
        assert_eq!(lcs_len(&a, &b), 4);
        assert_eq!(lcs_len::<char>(&[], &b), 0);
    }

    #[test]
    fn precision_and_recall_may_come_from_different_references() {
        // Ref 1 gives precision 1 (all 2 hyp tokens matched), ref 2 gives recall 1.
        let s = score("a b", &["a b c d", "a"]);
        assert_eq!(s, f_measure(1.0, 1.0));
        assert!((s - 1.0).abs() < 1e-15);
    }

    #[test]
    fn hand_computed_rouge_l() {
        // LCS("a x b", "a b c") = 2: P = 2/3, R = 2/3, F = 2/3.
        let s = score("a x b", &["a b c"]);
        assert!((s - 2.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn empty_hypothesis_matches_only_an_empty_reference() {
        assert_eq!(score("", &["a dog"]), 0.0);
        assert_eq!(score("", &[""]), f_measure(1.0, 1.0));
    }
}
