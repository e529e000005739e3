//! Word lists observed from the official tool (each entry was confirmed by running the
//! jar on `w. x`, `W. x`, `w.`, `w. 5`, `x. W`; see docs/tokenizer.md).

/// Words that keep a following period in any letter case (`st.`, `etc.`, `mr.`).
pub(crate) const ABBREV_ANY: &[&str] = &[
    "adj", "adm", "adv", "al", "ala", "apr", "ariz", "assn", "aug", "ave", "blvd", "bros", "calif",
    "capt", "cf", "co", "col", "colo", "conn", "corp", "cos", "cpl", "ct", "dak", "dec", "dept",
    "dr", "esq", "est", "etc", "ext", "feb", "fla", "fri", "ft", "ga", "gen", "gov", "hon", "inc",
    "ind", "intl", "jan", "jos", "jr", "jul", "jun", "kan", "kans", "ky", "lt", "ltd", "maj",
    "mar", "md", "mich", "minn", "mme", "mo", "mon", "mont", "mr", "mrs", "ms", "mt", "natl",
    "neb", "nev", "nov", "oct", "okla", "penn", "ph", "plc", "pres", "prof", "rd", "rep", "rev",
    "sen", "sep", "sept", "sgt", "sq", "sr", "st", "ste", "supt", "tenn", "thu", "thurs", "tue",
    "tues", "univ", "va", "vs", "vt", "wed", "wis", "wisc", "wyo",
];

/// Words that keep a following period only when capitalised (`Mass.`, not `mass.`).
pub(crate) const ABBREV_CAP: &[&str] = &[
    "ark", "del", "ill", "la", "mass", "miss", "ore", "pa", "tex", "wash",
];

/// Words that keep a following period only before a digit (`no. 5`).
pub(crate) const ABBREV_NUM: &[&str] =
    &["art", "ca", "fig", "figs", "no", "nos", "op", "pp", "prop"];

/// Capitalised words before which a single letter's period is split off (`x. The`).
pub(crate) const SENTENCE_STARTERS: &[&str] = &[
    "a",
    "about",
    "according",
    "after",
    "an",
    "as",
    "at",
    "but",
    "earlier",
    "he",
    "her",
    "here",
    "however",
    "if",
    "in",
    "it",
    "last",
    "many",
    "more",
    "now",
    "once",
    "one",
    "other",
    "our",
    "she",
    "since",
    "so",
    "some",
    "such",
    "that",
    "the",
    "their",
    "then",
    "there",
    "these",
    "they",
    "this",
    "we",
    "what",
    "when",
    "while",
    "yet",
    "you",
];

/// Whole words the official tool splits in two (case-insensitive; split point in bytes).
pub(crate) const SPLIT_WORDS: &[(&str, usize)] = &[
    ("cannot", 3),
    ("gonna", 3),
    ("gotta", 3),
    ("wanna", 3),
    ("gimme", 3),
    ("lemme", 3),
];

/// Top-level domains after which `/path` stays in the token (`google.com/maps`).
pub(crate) const URL_TLDS: &[&str] = &[
    "com", "org", "net", "edu", "gov", "mil", "int", "info", "biz",
];
