//! METEOR 1.5 as pycocoevalcap runs it (`meteor-1.5.jar -stdio -l en -norm`), without Java.
//!
//! Each piece is checked against the official jar (capeval/tests/test_meteor_*.py): the
//! normaliser, the stemmer, the exact, stem, synonym and paraphrase matchers, the
//! beam-search aligner and the scorer. The resources (the jar's word lists and WordNet
//! files, and the paraphrase table) are compiled once into a cache file (`build`) that
//! later runs memory-map (`Meteor::open`).

pub mod align;
pub mod normalise;
pub mod paraphrase;
pub mod score;
pub mod stem;
pub mod synonym;
pub mod tables;

use std::path::Path;

use rayon::prelude::*;
use rustc_hash::FxHashMap;

use align::{java_hash, Aligner, Sentence, Word};
use normalise::Normaliser;
use paraphrase::{Paraphrases, TwoWordRanges};
use score::Stats;
use stem::EnglishStemmer;
use synonym::Synonyms;
use tables::{AlignedBytes, Sections, StringTable, Writer};

/// The matchers to run after exact and stem (the official setting runs both).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Modules {
    pub synonym: bool,
    pub paraphrase: bool,
}

impl Modules {
    pub const ALL: Modules = Modules { synonym: true, paraphrase: true };
}

/// The jar's resource texts, as read from the jar and its data directory.
pub struct ResourceTexts<'a> {
    /// `nonbreaking/english.prefixes`
    pub prefixes: &'a str,
    /// `function/english.words`
    pub function_words: &'a str,
    /// `synonym/english.synsets` and `synonym/english.exceptions`
    pub synsets: &'a str,
    pub exceptions: &'a str,
}

/// Compile the resources into the bytes of a cache file; `paraphrases` reads the
/// gzip-compressed paraphrase table (`paraphrase-en.gz`).
pub fn build(texts: &ResourceTexts, paraphrases: impl std::io::Read) -> Result<Vec<u8>, String> {
    let mut writer = Writer::default();
    writer.bytes("prefixes", texts.prefixes.as_bytes().to_vec());
    StringTable::write(&mut writer, "function", texts.function_words.lines());
    synonym::write(&mut writer, texts.synsets, texts.exceptions)?;
    paraphrase::write_gzip(&mut writer, paraphrases)
        .map_err(|e| format!("paraphrase table: {e}"))?;
    Ok(writer.finish())
}

enum Backing {
    Mapped(memmap2::Mmap),
    Heap(AlignedBytes),
}

impl Backing {
    fn bytes(&self) -> &[u8] {
        match self {
            Backing::Mapped(map) => map,
            Backing::Heap(bytes) => bytes.as_bytes(),
        }
    }
}

/// The tables of a cache file, borrowed from it.
struct Tables<'a> {
    function_words: StringTable<'a>,
    synonyms: Synonyms<'a>,
    paraphrases: Paraphrases<'a>,
}

impl<'a> Tables<'a> {
    fn read(bytes: &'a [u8]) -> Result<Self, String> {
        let sections = Sections::parse(bytes)?;
        Ok(Tables { function_words: sections.string_table("function")?,
                    synonyms: Synonyms::read(&sections)?,
                    paraphrases: Paraphrases::read(&sections)? })
    }
}

/// METEOR with its resources loaded: scores hypotheses against references.
pub struct Meteor {
    backing: Backing,
    normaliser: Normaliser,
}

/// Java's StringTokenizer delimiters.
fn words(line: &str) -> impl Iterator<Item = &str> {
    line.split([' ', '\t', '\n', '\r', '\x0C']).filter(|w| !w.is_empty())
}

/// The ids of a line's words, giving new words the next id.
fn intern<'s>(vocab: &mut FxHashMap<&'s str, u32>, line: &'s str) -> Vec<u32> {
    words(line).map(|w| {
        let next = vocab.len() as u32;
        *vocab.entry(w).or_insert(next)
    }).collect()
}

impl Meteor {
    /// Memory-map a cache file written from `build`.
    pub fn open(path: &Path) -> Result<Self, String> {
        let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
        // Safety: the cache is written to a new file and renamed into place, never
        // written in place, so the mapped bytes do not change under us.
        let map = unsafe { memmap2::Mmap::map(&file) }
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Self::with_backing(Backing::Mapped(map)).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// From the bytes of a cache file.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        Self::with_backing(Backing::Heap(AlignedBytes::new(bytes)))
    }

    fn with_backing(backing: Backing) -> Result<Self, String> {
        Tables::read(backing.bytes())?; // every offset checked once, here
        let prefixes = Sections::parse(backing.bytes())?.bytes("prefixes")?;
        let prefixes = std::str::from_utf8(prefixes).map_err(|e| format!("prefixes: {e}"))?;
        let normaliser = Normaliser::english(prefixes);
        Ok(Meteor { backing, normaliser })
    }

    fn tables(&self) -> Tables<'_> {
        Tables::read(self.backing.bytes()).expect("checked when opened")
    }

    /// Number of phrase pairs in the paraphrase table.
    pub fn paraphrase_pairs(&self) -> usize {
        self.tables().paraphrases.len()
    }

    /// A line as the aligner sees it: normalised, then lower-cased.
    pub fn prepare(&self, line: &str) -> String {
        // Lower-case letters, digits and spaces are what the PTB tokenizer hands over, and
        // none of the normaliser's rewrites touches them: its word pass only collapses
        // the spaces.
        if line.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b' ') {
            return line.split(' ').filter(|w| !w.is_empty()).collect::<Vec<_>>().join(" ");
        }
        self.normaliser.normalise(line).to_lowercase()
    }

    /// The statistics of each `hypotheses[i]` against its best reference among
    /// `references[i]` (the first with the highest score, as the jar chooses).
    ///
    /// As pycocoevalcap's wrapper does, `|||` is removed from hypotheses; references are
    /// taken whole (the wrapper would split them there: a desynchronisation, not a rule).
    pub fn segments(&self, hypotheses: &[String], references: &[Vec<String>],
                    modules: Modules) -> Vec<Stats> {
        assert_eq!(hypotheses.len(), references.len(), "one list of references per hypothesis");
        let (hyps, refs): (Vec<String>, Vec<Vec<String>>) = rayon::join(
            || hypotheses.par_iter().map(|h| self.prepare(&h.replace("|||", ""))).collect(),
            || references.par_iter()
                .map(|rs| rs.iter().map(|r| self.prepare(r)).collect()).collect(),
        );
        // Each distinct word is stemmed and looked up once, not once per occurrence.
        let mut vocab: FxHashMap<&str, u32> = FxHashMap::default();
        let hyp_ids: Vec<Vec<u32>> = hyps.iter().map(|h| intern(&mut vocab, h)).collect();
        let ref_ids: Vec<Vec<Vec<u32>>> = refs.iter()
            .map(|rs| rs.iter().map(|r| intern(&mut vocab, r)).collect()).collect();
        let mut distinct: Vec<(&str, u32)> = vocab.into_iter().collect();
        distinct.sort_unstable_by_key(|&(_, id)| id);

        let tables = self.tables();
        let mut word_of: Vec<Word> = distinct.par_iter()
            .map_init(EnglishStemmer::new, |stemmer, &(w, _)| self.word(&tables, stemmer, w))
            .collect();
        if modules.synonym {
            let sets: Vec<Vec<u32>> =
                distinct.par_iter().map(|&(w, _)| tables.synonyms.sets(w)).collect();
            for (word, synonyms) in word_of.iter_mut().zip(synonym::neighbours(&sets)) {
                word.synonyms = synonyms;
            }
        }
        let paraphrases = modules.paraphrase.then_some(&tables.paraphrases);
        let aligner = Aligner { synonyms: modules.synonym, paraphrases };
        hyp_ids.par_iter().zip(&ref_ids).map_init(TwoWordRanges::default, |memo, (hyp, refs)| {
            let mut sentence = |ids| {
                Sentence::new(ids, &word_of, paraphrases.map(|table| (table, &mut *memo)))
            };
            let test = sentence(hyp);
            let mut best: Option<(f64, Stats)> = None;
            for r in refs {
                let stats = Stats::of(&aligner.align(&test, &sentence(r)));
                let score = stats.score();
                if best.as_ref().is_none_or(|(b, _)| score > *b) {
                    best = Some((score, stats));
                }
            }
            best.map(|(_, s)| s).unwrap_or_default()
        }).collect()
    }

    /// The statistics of one hypothesis against its references (see `segments`).
    pub fn segment(&self, hypothesis: &str, references: &[String]) -> Stats {
        self.segments(&[hypothesis.to_string()], &[references.to_vec()], Modules::ALL)[0]
    }

    fn word(&self, tables: &Tables, stemmer: &EnglishStemmer, word: &str) -> Word {
        Word {
            hash: java_hash(word),
            stem_hash: java_hash(&stemmer.stem(word)),
            // The jar lower-cases before the look-up; `prepare` has done so already.
            function: tables.function_words.find(word).is_some(),
            phrase_id: tables.paraphrases.word_id(word),
            synonyms: Vec::new(), // from all the words' synonym sets (see `segments`)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meteor() -> Meteor {
        let texts = ResourceTexts { prefixes: "Mr\n", function_words: "a\nthe\non\n",
                                    synsets: "bike\n9\nbicycle\n9\n", exceptions: "" };
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        std::io::Write::write_all(&mut gz, b"0.5\nman\nguy\n").unwrap();
        let table = gz.finish().unwrap();
        Meteor::from_bytes(&build(&texts, table.as_slice()).unwrap()).unwrap()
    }

    #[test]
    fn plain_lines_skip_the_normaliser_unchanged() {
        let m = meteor();
        for line in ["a man on a bike", " two  dogs 3 ", "dotmulti x", "a b c", "", "   "] {
            assert_eq!(m.prepare(line), m.normaliser.normalise(line).to_lowercase(), "{line:?}");
        }
    }

    #[test]
    fn every_matcher_counts_and_the_best_reference_wins() {
        let m = meteor();
        let refs = vec!["a guy on a bicycle".to_string(), "the man on a bike".to_string()];
        let s = m.segment("the man on a bike", &refs);
        // The second reference is identical: all exact, one chunk.
        assert_eq!((s.test_matches, s.chunks), (5.0, 1.0));
        let s = m.segment("a man on a bike", &refs[..1]);
        // exact a, on, a; paraphrase man = guy; synonym bike = bicycle.
        assert_eq!(s.stage[align::EXACT][2], 3.0); // function words, exactly
        assert_eq!(s.stage[align::SYNONYM][0], 1.0);
        assert_eq!(s.stage[align::PARAPHRASE][0], 1.0);
        assert_eq!(s.chunks, 1.0);
    }

    #[test]
    fn hypotheses_lose_their_triple_bars_as_in_the_official_wrapper() {
        let m = meteor();
        let refs = vec!["a man".to_string()];
        assert_eq!(m.segment("a ||| man", &refs), m.segment("a man", &refs));
    }
}
