//! Reads captions, one per line, on stdin; writes capeval's tokens, one line each.
//!
//! By default the lines are one official batch (the official lexer looks across lines, so a
//! caption's tokens can depend on the next one): `tokenize_batch`. With `--standalone`
//! each line is tokenized on its own, as if it ended the input: `tokenize`.
//! `cargo run --release --example ptb [-- --standalone] < captions.txt`
use std::io::{self, BufRead, Write};

fn main() {
    let standalone = std::env::args().any(|a| a == "--standalone");
    let stdin = io::stdin();
    let lines: Vec<String> = stdin
        .lock()
        .lines()
        .map(|l| l.expect("stdin must be UTF-8"))
        .collect();
    let toks = if standalone {
        lines
            .iter()
            .map(|l| capeval_core::ptb::tokenize(l))
            .collect()
    } else {
        capeval_core::ptb::tokenize_batch(&lines)
    };
    let mut out = io::BufWriter::new(io::stdout().lock());
    for t in toks {
        writeln!(out, "{t}").unwrap();
    }
}
