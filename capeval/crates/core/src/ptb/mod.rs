//! Clone of Stanford CoreNLP 3.4.1 `PTBTokenizer -preserveLines -lowerCase` followed by
//! pycocoevalcap's punctuation removal, written from the official tool's observed
//! behaviour (see docs/tokenizer.md).
//!
//! Stages: [`normalise`] maps characters to lexer symbols, [`lexer`] cuts them into
//! PTB tokens, and the sink below lowercases each token (Java `toLowerCase` rules) and
//! drops the punctuation tokens pycocoevalcap removes.

mod lexer;
mod normalise;
mod tables;
mod words;

use std::cell::RefCell;

/// Tokens pycocoevalcap drops (its list, as it compares after `-lowerCase`).
const DROPPED: [&str; 13] = [
    "''", "'", "``", "`", ".", "?", "!", ",", ":", "-", "--", "...", ";",
];

thread_local! {
    static SYMS: RefCell<(Vec<u32>, Vec<u32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

fn push_lower(out: &mut String, tok: &str) {
    let start = out.len();
    if tok.is_ascii() {
        out.extend(tok.bytes().map(|b| b.to_ascii_lowercase() as char));
    } else {
        out.push_str(&tok.to_lowercase());
    }
    if DROPPED.contains(&&out[start..]) {
        out.truncate(start);
    }
}

/// Tokens of one caption exactly as pycocoevalcap's tokenizer wrapper returns them,
/// joined by single spaces, when the caption is the last line of the batch.
///
/// The official lexer looks past the end of a line (a single capital letter's period is
/// split off when the next line starts with `The`, `A`, ...; `no.` keeps its period when
/// the next line starts with a digit): use [`tokenize_with_next`] or [`tokenize_batch`]
/// to reproduce a whole batch.
pub fn tokenize(caption: &str) -> String {
    tokenize_with_next(caption, None)
}

/// As [`tokenize`], for a caption followed in the batch by `next` (the next caption that
/// is not blank; `None` when it is the last).
pub fn tokenize_with_next(caption: &str, next: Option<&str>) -> String {
    SYMS.with(|syms| {
        let mut syms = syms.borrow_mut();
        let (cur, nxt) = &mut *syms;
        normalise::normalise(caption, cur);
        nxt.clear();
        if let Some(next) = next {
            // Only the first word of the next line can matter.
            let head = next.trim_start();
            let cut = head.char_indices().nth(24).map_or(head.len(), |(k, _)| k);
            normalise::normalise(&head[..cut], nxt);
        }
        let mut out = String::with_capacity(caption.len() + 8);
        lexer::Lexer::new(cur, nxt, |tok: &str| {
            let had = out.len();
            if had > 0 {
                out.push(' ');
            }
            push_lower(&mut out, tok);
            if out.len() == had + usize::from(had > 0) {
                out.truncate(had);
            }
        })
        .run();
        out
    })
}

/// Whether the official lexer treats the line as blank (skips it when looking ahead).
fn is_blank(caption: &str) -> bool {
    if caption.bytes().any(|b| b.is_ascii_graphic()) {
        return false;
    }
    if caption.is_ascii() {
        return true;
    }
    let mut v = Vec::new();
    normalise::normalise(caption, &mut v);
    v.iter().all(|&c| c == ' ' as u32)
}

/// Tokens of every caption of one official batch (captions in the order the wrapper
/// writes them), in parallel.
pub fn tokenize_batch<S: AsRef<str> + Sync>(captions: &[S]) -> Vec<String> {
    use rayon::prelude::*;
    let blank: Vec<bool> = captions.par_iter().map(|c| is_blank(c.as_ref())).collect();
    let mut next_nonblank = vec![usize::MAX; captions.len()];
    let mut nxt = usize::MAX;
    for k in (0..captions.len()).rev() {
        next_nonblank[k] = nxt;
        if !blank[k] {
            nxt = k;
        }
    }
    (0..captions.len())
        .into_par_iter()
        .map(|k| {
            let next = captions.get(next_nonblank[k]).map(|c| c.as_ref());
            tokenize_with_next(captions[k].as_ref(), next)
        })
        .collect()
}
