//! The English stemmer of METEOR's stem matcher.
//!
//! meteor-1.5.jar stems with the Snowball English stemmer of its time. The
//! `rust-stemmers` crate's English stemmer gives the same stem on every word of the
//! WordNet vocabulary in the jar (154,248 words; capeval/tests/test_meteor_stemmer.py
//! checks all of them against the jar), so we use it rather than writing one.

use rust_stemmers::{Algorithm, Stemmer};

/// A reusable English stemmer (cheap to create; not shared between threads).
pub struct EnglishStemmer(Stemmer);

impl EnglishStemmer {
    pub fn new() -> Self {
        EnglishStemmer(Stemmer::create(Algorithm::English))
    }

    /// The stem of one (lower-case) word.
    pub fn stem(&self, word: &str) -> String {
        self.0.stem(word).into_owned()
    }
}

impl Default for EnglishStemmer {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stems_like_the_jar() {
        // From the jar's own stemmer (shared/reference/official-outputs/meteor_stems.tsv).
        let stemmer = EnglishStemmer::new();
        for (word, stem) in [("running", "run"), ("flies", "fli"), ("happily", "happili"),
                             ("'colgate'", "colgat"), ("generously", "generous")] {
            assert_eq!(stemmer.stem(word), stem, "{word}");
        }
    }
}
