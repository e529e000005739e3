//! METEOR 1.5 as pycocoevalcap runs it (`-l en -norm`), without Java.
//!
//! Built up piece by piece, each tested against the official jar: so far the stemmer and the normaliser.

pub mod normalise;
pub mod stem;
