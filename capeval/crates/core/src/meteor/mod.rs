//! METEOR 1.5 as pycocoevalcap runs it (`-l en -norm`), without Java.
//!
//! Built up piece by piece, each tested against the official jar: the normaliser, the
//! stemmer, the exact and stem matchers, the beam-search aligner and the scorer so far;
//! the synonym and paraphrase matchers come next.

pub mod align;
pub mod normalise;
pub mod paraphrase;
pub mod score;
pub mod stem;
pub mod synonym;

use rustc_hash::FxHashSet;

use align::Aligner;
use normalise::Normaliser;
use paraphrase::Paraphrases;
use score::Stats;
use stem::EnglishStemmer;
use synonym::Synonyms;

/// Everything METEOR needs, loaded once.
pub struct Meteor {
    normaliser: Normaliser,
    function_words: FxHashSet<String>,
    stemmer: EnglishStemmer,
    synonyms: Option<Synonyms>,
    paraphrases: Option<Paraphrases>,
}

/// Java's StringTokenizer delimiters.
fn words(line: &str) -> Vec<&str> {
    line.split([' ', '\t', '\n', '\r', '\x0C']).filter(|w| !w.is_empty()).collect()
}

impl Meteor {
    /// `prefixes`: the jar's nonbreaking/english.prefixes; `function_words`: its
    /// function/english.words (one word per line).
    pub fn new(prefixes: &str, function_words: &str) -> Self {
        Meteor {
            normaliser: Normaliser::english(prefixes),
            function_words: function_words.lines().map(str::to_string).collect(),
            stemmer: EnglishStemmer::new(),
            synonyms: None,
            paraphrases: None,
        }
    }

    /// Switch the synonym matcher on with these WordNet files.
    pub fn with_synonyms(mut self, synonyms: Synonyms) -> Self {
        self.synonyms = Some(synonyms);
        self
    }

    /// Switch the paraphrase matcher on with this table.
    pub fn with_paraphrases(mut self, paraphrases: Paraphrases) -> Self {
        self.paraphrases = Some(paraphrases);
        self
    }

    /// A line as the aligner sees it: normalised, then lower-cased.
    pub fn prepare(&self, line: &str) -> String {
        self.normaliser.normalise(line).to_lowercase()
    }

    /// The statistics of `hypothesis` against its best reference (the first with the
    /// highest score, as the jar chooses).
    pub fn segment(&self, hypothesis: &str, references: &[String]) -> Stats {
        let hyp = self.prepare(hypothesis);
        let hyp_words = words(&hyp);
        let aligner = Aligner { function_words: &self.function_words, stemmer: &self.stemmer,
                                synonyms: self.synonyms.as_ref(),
                                paraphrases: self.paraphrases.as_ref() };
        let mut best: Option<(f64, Stats)> = None;
        for reference in references {
            let r = self.prepare(reference);
            let stats = Stats::of(&aligner.align(&hyp_words, &words(&r)));
            let score = stats.score();
            if best.as_ref().is_none_or(|(b, _)| score > *b) {
                best = Some((score, stats));
            }
        }
        best.map(|(_, s)| s).unwrap_or_default()
    }
}
