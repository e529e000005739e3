//! capeval-core: the per-token work of the MS COCO caption evaluation, in pure Rust.
//!
//! Every metric reproduces pycocoevalcap 1.2's arithmetic, including the order of
//! floating-point sums where that decides the last bits (see `numeric`).

pub mod bleu;
pub mod bootstrap;
pub mod cider;
pub mod corpus;
pub mod evaluate;
pub mod meteor;
pub mod numeric;
pub mod ptb;
pub mod rouge;
