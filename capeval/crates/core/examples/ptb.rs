//! Reads captions, one per line, on stdin; writes capeval's tokens, one line each.
//! The lines are treated as one official batch (the official lexer looks across lines).
//! `cargo run --release --example ptb < captions.txt`
use std::io::{self, BufRead, Write};

fn main() {
    let stdin = io::stdin();
    let lines: Vec<String> = stdin.lock().lines().map(|l| l.expect("stdin must be UTF-8")).collect();
    let toks = capeval_core::ptb::tokenize_batch(&lines);
    let mut out = io::BufWriter::new(io::stdout().lock());
    for t in toks {
        writeln!(out, "{t}").unwrap();
    }
}
