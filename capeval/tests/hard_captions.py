"""A deterministic corpus of hard captions for differential tests of the PTB tokenizer.

``hard_captions(n, seed)`` returns ``n`` (category, caption) pairs. Most captions are
realistic COCO-like sentences ("a man riding a horse on the beach") with one or more hard
items inserted (a contraction, a quote, a currency, an emoji, a control character ...);
the rest are pure fragments of hard items with no sentence around them. Items are glued
to their neighbours in every way (spaced, attached before, attached after, both), so the
tokenizer's context rules get exercised, not only its single-token rules.

Pure standard library and deterministic for a seed (``random.Random(seed)`` only, no
hashing of str, no set iteration), so the corpus and the allow-list of known differences
built from it stay stable across Python versions and machines.

Category ``line_breaks`` holds captions with ``\\r``, ``\\x0b``, ``\\x0c``, ``\\x85``,
U+2028, U+2029 and ``\\n``. The official tool emits extra output lines for all of them
but ``\\n`` (which its wrapper replaces by a space), so every later caption lands on the
wrong image; the oracle and capeval both treat them as spaces. No other category
contains them.
"""

from __future__ import annotations

import random
from collections.abc import Callable

__all__ = ["CATEGORY_WEIGHTS", "LINE_BREAKING", "hard_captions"]

# The characters that desynchronise the official tool (besides "\n", which its wrapper
# replaces by a space). Kept out of every category but line_breaks.
LINE_BREAKING = "\r\x0b\x0c\x85\u2028\u2029"

# --------------------------------------------------------------------------------------
# Sentence material
# --------------------------------------------------------------------------------------

TEMPLATES = [
    "a man riding a horse on the beach",
    "a woman holding an umbrella in the rain",
    "two dogs playing with a frisbee in a park",
    "a plate of food with broccoli and rice",
    "a group of people standing around a table",
    "a cat sitting on top of a laptop computer",
    "a red double decker bus driving down the street",
    "a kitchen with a stove and a refrigerator",
    "a young boy swinging a baseball bat",
    "a giraffe standing next to a tall tree",
    "an airplane flying over a city at night",
    "a bathroom with a toilet and a sink",
    "a pizza with cheese and pepperoni on a table",
    "a person on a snowboard jumping in the air",
    "a train traveling down the tracks near a station",
    "a bowl of fruit sitting on a wooden counter",
    "a little girl eating a slice of cake",
    "several elephants walking through the tall grass",
    "a skateboarder doing a trick on a ramp",
    "a stop sign on the corner of a street",
    "a man in a suit and tie talking on a cell phone",
    "a bunch of bananas hanging from a hook",
    "a living room with a couch and a television",
    "people flying kites on a windy day",
    "a teddy bear sitting on a bed",
    "a clock tower in the middle of a town",
    "a surfer riding a large wave in the ocean",
    "a motorcycle parked on the side of the road",
    "a herd of sheep grazing on a green hillside",
    "a tennis player swinging a racket at a ball",
    "a black and white photo of a city street",
    "A close up of a sandwich on a plate.",
    "There is a dog laying on the floor.",
    "The man is cutting a cake with a knife",
    "Two zebras are standing in a field.",
    "An old truck is parked in front of a building",
    "Some boats docked at a harbor",
    "a vase filled with flowers on a window sill",
    "a baby elephant following its mother",
    "a fire hydrant next to a brick wall",
]

WORDS = sorted({w.lower().strip(".") for t in TEMPLATES for w in t.split()})


def _pick(rng: random.Random, items):
    return items[rng.randrange(len(items))]


def _glue(rng: random.Random, words: list[str], item: str) -> list[str]:
    """Insert ``item`` into ``words`` at a random place, spaced or attached."""
    if not words:
        return [item]
    pos = rng.randrange(len(words) + 1)
    mode = rng.randrange(4)  # 0: own word, 1: attach to previous, 2: to next, 3: both
    out = list(words)
    if mode == 1 and pos > 0:
        out[pos - 1] = out[pos - 1] + item
    elif mode == 2 and pos < len(out):
        out[pos] = item + out[pos]
    elif mode == 3 and 0 < pos < len(out):
        out[pos - 1 : pos + 1] = [out[pos - 1] + item + out[pos]]
    else:
        out.insert(pos, item)
    return out


def _sentence(rng: random.Random, items: list[str], glue: bool = True) -> str:
    """A template with ``items`` inserted, optionally capitalised and with a final period."""
    words = _pick(rng, TEMPLATES).split()
    for item in items:
        if glue:
            words = _glue(rng, words, item)
        else:
            words.insert(rng.randrange(len(words) + 1), item)
    text = " ".join(words)
    r = rng.random()
    if r < 0.25:
        text = text[:1].upper() + text[1:]
    elif r < 0.3:
        text = text.upper()
    r = rng.random()
    if r < 0.3:
        text += "."
    elif r < 0.35:
        text += " ."
    return text


def _in_sentence(pool: list[str], k_max: int = 2, glue: bool = True):
    """A generator of template sentences holding 1..k_max items from ``pool``."""

    def gen(rng: random.Random) -> str:
        k = 1 + rng.randrange(k_max)
        return _sentence(rng, [_pick(rng, pool) for _ in range(k)], glue)

    return gen


def _mixed(*gens_and_weights):
    """Choose one of several generators by weight."""
    total = sum(w for _, w in gens_and_weights)

    def gen(rng: random.Random) -> str:
        r = rng.random() * total
        for g, w in gens_and_weights:
            r -= w
            if r < 0:
                return g(rng)
        return gens_and_weights[-1][0](rng)

    return gen


# --------------------------------------------------------------------------------------
# Hard items, by category
# --------------------------------------------------------------------------------------

CONTRACTIONS = [
    "don't", "doesn't", "isn't", "aren't", "wasn't", "weren't", "haven't", "hasn't",
    "couldn't", "wouldn't", "shouldn't", "didn't", "ain't", "shan't", "needn't", "mustn't",
    "can't", "won't", "cannot", "gonna", "wanna", "gimme", "gotta", "lemme", "dunno",
    "it's", "he's", "she's", "that's", "what's", "there's", "here's", "let's",
    "they're", "we're", "you're", "we've", "they've", "i've", "you'll", "i'll", "it'll",
    "she'd", "i'd", "they'd", "i'm", "I'm", "I'M", "DON'T", "Can't", "CANNOT", "Won't",
    "o'clock", "ma'am", "c'mon", "'tis", "'twas", "y'all", "'em", "rock 'n' roll",
    "rock'n'roll", "fish 'n chips", "wouldn't've", "y'know", "n't", "'s", "'re", "'ll",
    "'d", "'m", "'ve", "s'more", "o'brien", "O'Neil", "d'artagnan", "l'oreal",
    "don’t", "it’s", "can’t", "I’m", "they’re", "won’t", "o’clock", "don`t", "it`s",
    "dog's", "dogs'", "James's", "boss'", "children's", "men's", "the cat's toy",
    "the girls' bikes", "Jones'", "McDonald's", "dog’s", "dogs’", "it's'", "'s'",
    "90s", "'90s", "1990s", "the 90's", "’90s", "80's", "the '60s", "'08", "class of '99",
    "can''t", "do n't", "ca n't", "wo n't", "gon na", "d'ya", "howdy'", "'cause", "'til",
]

QUOTE_PAIRS = [
    ('"', '"'), ("'", "'"), ("`", "'"), ("``", "''"), ("“", "”"), ("‘", "’"),
    ("„", "“"), ("‚", "‘"), ("«", "»"), ("»", "«"), ("‹", "›"), ("＂", "＂"),
    ("‟", "”"), ("‛", "’"), ("「", "」"), ("『", "』"), ("\x91", "\x92"), ("\x93", "\x94"),
    ("''", "''"), ("``", "``"), ('"', "'"), ("'", '"'), ("“", '"'), ("´", "´"), ("′", "″"),
]
QUOTE_CHARS = sorted({c for pair in QUOTE_PAIRS for c in pair} | {'"""', "'''", "```"})


def _quotes(rng: random.Random) -> str:
    words = _pick(rng, TEMPLATES).split()
    r = rng.random()
    if r < 0.55:
        # wrap a span of words in a pair, attached or spaced
        i = rng.randrange(len(words))
        j = min(len(words), i + 1 + rng.randrange(3))
        op, cl = _pick(rng, QUOTE_PAIRS)
        if rng.random() < 0.8:
            words[i] = op + words[i]
            words[j - 1] = words[j - 1] + cl
        else:
            words[j:j] = [cl]
            words[i:i] = [op]
    elif r < 0.8:
        # a lone quote character anywhere
        words = _glue(rng, words, _pick(rng, QUOTE_CHARS))
    else:
        # the whole caption quoted, perhaps with a trailing period inside or outside
        op, cl = _pick(rng, QUOTE_PAIRS)
        body = " ".join(words)
        return _pick(rng, [f"{op}{body}{cl}", f"{op}{body}.{cl}", f"{op}{body}{cl}.",
                           f"{op} {body} {cl}", f"he said {op}{body}{cl}"])
    return " ".join(words)


DASHES = ["-", "--", "---", "----", "–", "—", "―", "‒", "−", "‐", "‑", "﹣", "－", "⁃",
          "~", "\x96", "\x97", "–-", "—–", "- -"]


def _dashes(rng: random.Random) -> str:
    d = _pick(rng, DASHES)
    a, b = _pick(rng, WORDS), _pick(rng, WORDS)
    shape = _pick(rng, [f"{a}{d}{b}", f"{a} {d} {b}", f"{a}{d} {b}", f"{a} {d}{b}", f"{d}{a}",
                        f"{a}{d}", f"{d}", f"{d}{d}", f"5{d}10", f"{a}{d}{b}{d}{a}"])
    if rng.random() < 0.15:
        return shape
    return _sentence(rng, [shape], glue=False)


BRACKET_PAIRS = [("(", ")"), ("[", "]"), ("{", "}"), ("<", ">"), ("（", "）"), ("〈", "〉"),
                 ("⟨", "⟩"), ("【", "】"), ("«", "»"), ("((", "))"), ("([", "])")]
BRACKET_ITEMS = ["(", ")", "[", "]", "{", "}", "<", ">", "()", "[]", "{}", "<>", "(s)",
                 "dog(s)", "a<b", "a>b", "<b>", "</b>", "<br/>", "<br>", "<3", "->", "<-",
                 "=>", ">>", "<<", "<p>hi</p>", "f(x)", "x[0]", "{a:b}", ":(", "(:", ")(",
                 "-LRB-", "-RRB-", "-lrb-", "-LSB-", "-RCB-", "<a href=\"x\">", "<unk>"]


def _brackets(rng: random.Random) -> str:
    if rng.random() < 0.5:
        words = _pick(rng, TEMPLATES).split()
        i = rng.randrange(len(words))
        j = min(len(words), i + 1 + rng.randrange(3))
        op, cl = _pick(rng, BRACKET_PAIRS)
        if rng.random() < 0.75:
            words[i] = op + words[i]
            words[j - 1] = words[j - 1] + cl
        else:
            words[j:j] = [cl]
            words[i:i] = [op]
        if rng.random() < 0.15:  # unbalanced
            words.pop(rng.randrange(len(words)))
        return " ".join(words)
    return _sentence(rng, [_pick(rng, BRACKET_ITEMS)])


ABBREVIATIONS = [
    "Mr.", "Mrs.", "Ms.", "Dr.", "Prof.", "Sr.", "Jr.", "St.", "Mt.", "Ft.", "Ave.", "Blvd.",
    "Rd.", "Inc.", "Ltd.", "Co.", "Corp.", "Bros.", "U.S.", "U.K.", "U.S.A.", "N.Y.", "D.C.",
    "L.A.", "E.U.", "etc.", "p.m.", "a.m.", "P.M.", "A.M.", "No.", "no.", "vs.", "v.", "e.g.",
    "i.e.", "approx.", "Jan.", "Feb.", "Aug.", "Sept.", "Oct.", "Dec.", "Mon.", "Gen.",
    "Gov.", "Sen.", "Rep.", "Capt.", "Lt.", "Sgt.", "ft.", "lbs.", "oz.", "in.", "min.",
    "Ph.D.", "M.D.", "B.A.", "A.", "J.", "x.", "u.s.", "mr.", "dr.", "cf.", "al.", "et al.",
    "Calif.", "Mass.", "Wash.", "Fla.", "Ariz.", "Jan", "Mr", "US", "ca.", "Ste.", "Mme.",
]


def _abbreviations(rng: random.Random) -> str:
    ab = _pick(rng, ABBREVIATIONS)
    words = _pick(rng, TEMPLATES).rstrip(".").split()
    r = rng.random()
    if r < 0.3:  # sentence-final
        end = _pick(rng, ["", "", " .", ".", "!", " ?", "..."])
        text = " ".join([*words, ab]) + end
    elif r < 0.5:  # before a capitalised word
        text = " ".join([*words, ab, _pick(rng, ["Smith", "The", "A", "Street", "I", "5"]),
                         *_pick(rng, TEMPLATES).split()[:3]])
    elif r < 0.6:  # then a new sentence
        text = " ".join([*words, ab]) + " " + _pick(rng, TEMPLATES)
    else:  # mid-sentence, before a lowercase word or a number
        text = " ".join(_glue(rng, words, ab + " ") if rng.random() < 0.2
                        else _insert_word(rng, words, ab))
    if rng.random() < 0.2:
        text = text[:1].upper() + text[1:]
    return text


def _insert_word(rng: random.Random, words: list[str], item: str) -> list[str]:
    out = list(words)
    out.insert(rng.randrange(len(out) + 1), item)
    return out


NUMBERS = [
    "1,000", "10,000", "1,000,000", "3.14", "0.5", ".5", "5.", "1/2", "3 1/2", "2 3/4",
    "20-30", "20 - 30", "1st", "2nd", "3rd", "4th", "21st", "100th", "10:30", "10:30am",
    "10:30 a.m.", "9:45pm", "12:00:00", "1990s", "1990's", "-5", "+5", "- 5", "+-5", "±5",
    "555-1234", "(555) 555-1234", "555.123.4567", "1-800-555-1234", "+1 555 123 4567",
    "#5", "5x", "2x4", "2 x 4", "1.5m", "100km", "5'10\"", "6'", "12\"", "1.000,50",
    "10,000.50", "1e5", "3x3", "24/7", "9/11", "2014-05-03", "05/03/2014", "No.1", "v2.0",
    "mp3", "4k", "3D", "x10", "007", "1,2,3", "1.2.3", "3-4", "1-2-3", "0", "00", "12345678901",
    "3.14159265358979", "1 000", "1\u00a0000", "2½", "99.9", "1,5", "50/50", "3:2", "16:9",
    "1.", "2)", "(3)", "a1", "b2", "A4", "1a", "route 66", "I-95", "F-16", "747", "20's",
]

CURRENCIES = [
    "$5", "$5.99", "$ 5", "$1,000", "$.99", "$5-$10", "$5/hr", "5$", "$$", "$", "£5",
    "£5.50", "€5", "5€", "5 €", "€", "¢", "5¢", "99¢", "¥100", "¥", "US$5", "US$", "A$5",
    "C$10", "HK$", "₹100", "₩", "₽", "₺", "฿", "¤", "₿", "5 USD", "USD 5", "$5M", "$5k",
    "£", "£1m", "€2,50", "＄5", "￥5", "￡", "\x80", "\x805", "$-5", "-$5", "$5.", "(\u00a35)",
]

FRACTIONS = ["½", "¼", "¾", "⅓", "⅔", "⅕", "⅛", "⅞", "↉", "⅟", "1/4", "3/4", "1½", "3 ¼",
             "1⁄2", "3⁄4", "½-inch", "¼lb", "1/2-inch", "1 / 2", "1//2", "⁄", "¹⁄₂", "½½"]

PERCENTAGES = ["5%", "5 %", "50.5%", "100%", "%", "%%", "5‰", "５％", "5 percent", "-5%",
               "+5%", "5%-10%", "5-10%", "%5", "5%.", "(5%)", "5﹪", "٪", "0.5%", "1,000%"]

URLS = [
    "http://www.example.com", "https://coco.org/a/b?c=d&e=f", "www.x.com", "google.com",
    "ftp://x.org/file.txt", "http://x.org.", "(http://x.org)", "example.co.uk", "bit.ly/abc",
    "<http://x.org>", "http://x.org/a_b-c~d", "HTTP://WWW.EXAMPLE.COM/",
    "https://en.wikipedia.org/wiki/Dog_(disambiguation)", "www.cats.net/", "x.com/y#z",
    "http://127.0.0.1:8080/", "file:///tmp/a.jpg", "mailto:a@b.com", "image.jpg",
    "photo_01.png", "dog.gif", "a.b.c", "http://", "www.", "https://x.org/%20a", "x.org",
]

EMAILS = ["a@b.com", "john.doe@example.org", "user+tag@mail.co.uk", "x@y", "@user", "@",
          "name @ domain.com", "A@B.COM", "first_last@sub.domain.edu", "a@b", "@@",
          "me@127.0.0.1", "e-mail: a@b.com", "x@y.z.", "<a@b.com>", "(a@b.com)"]

HYPHENATED = [
    "well-known", "black-and-white", "t-shirt", "T-shirt", "x-ray", "re-enter", "two-story",
    "state-of-the-art", "Wi-Fi", "e-mail", "3-year-old", "hot-dog", "co-op", "mother-in-law",
    "self-", "anti-", "-ish", "pre-", "up-to-date", "one-way", "a-b-c-d-e-f", "well–known",
    "well—known", "well−known", "well‐known", "well‑known", "x-", "-x", "--x", "x--", "a-",
    "non-smoking", "high-speed", "double-decker", "so-called", "twenty-one", "1-year-old",
]

SLASHES = ["a/b", "and/or", "his/her", "w/", "w/o", "/", "//", "///", "a / b", "on/off",
           "km/h", "a\\b", "\\", "/a", "a/", "a/b/c", "black/white", "1/2/3", "n/a", "N/A",
           "s/he", "yes/no", "a/ b", "a /b", "⁄", "∕", "／", "a//b", "./", "/."]

SPECIAL_AMP = ["at&t", "AT&T", "R&D", "c++", "C++", "C#", "F#", ".NET", "Q&A", "b&w",
               "rock&roll", "&", "A&W", "S&P", "&c", "a & b", "&&", "a&", "&a", "g++",
               "x++", "++", "+", "a+", "A+", "b-", "B-", "1+1", "i++", "&&&", "M&M's", "P&G"]

ELLIPSES = ["...", "..", "....", ".....", "…", "……", ". . .", ". .", ". . . .", "...?",
            "?...", "!...", "...!", "..!", ".!.", "… …", ".…", "…."]

REPEATED_PUNCT = ["!!", "!!!", "?!", "!?", "??", "???", ",,", ";;", "::", "?!?", "!.", ".,",
                  ",.", "!,", "??!!", "--!", ".;", ";.", ":.", ":,", "!!!!!!!!", ",,,",
                  ".?", "?.", "!?!?", "‼", "⁇", "⁈", "⁉", "¡", "¿", "¡¡", "¿?", "!¡", "؟", "。",
                  "、", "，", "！", "？", "；", "：", "·", "•", "‧", "∙"]

EMOTICONS = [":)", ":(", ";)", ":-)", ":-(", ";-)", ":D", ":-D", ":P", ":p", ":-P", "XD", "xD",
             "<3", "</3", ":'(", "^_^", "^^", "o_O", "O_o", ":/", ":-/", "=)", "=(", "8)",
             ":o", ":O", "(:", "):", ":]", ":[", ":|", ":-|", ";P", ":*", ":3", "B)", "D:",
             "T_T", "-_-", ">_<", "(y)", "\\o/", "¯\\_(ツ)_/¯", "☺", "☹", ":))", ":((", ":)."]

HTML_ENTITIES = ["&amp;", "&lt;", "&gt;", "&quot;", "&#39;", "&nbsp;", "&apos;", "&#8217;",
                 "&#x27;", "&copy;", "&amp;amp;", "&;", "&foo;", "&#;", "&AMP;", "&Amp;",
                 "&#160;", "&#x2014;", "&mdash;", "&ndash;", "&hellip;", "&eacute;", "&amp",
                 "&lt", "&#12345;", "&#xD;", "&#10;", "&#0;", "a&amp;b", "&lt;b&gt;"]

NON_ASCII_WORDS = [
    "café", "naïve", "über", "Ångström", "İstanbul", "ß", "Straße", "STRASSE", "ẞ", "ﬁne",
    "ﬂower", "ﬀ", "ﬃ", "ﬄ", "ﬅ", "ﬆ", "Œuvre", "æsthetic", "Æ", "ø", "Ø", "łódź", "ŁÓDŹ",
    "résumé", "piñata", "jalapeño", "crème brûlée", "façade", "São Paulo", "Zürich", "Ærø",
    "ı", "I", "ǅ", "ǈ", "ǋ", "ŉ", "ǰ", "ﬗ", "αβγ", "Ωμέγα", "ΟΔΟΣ", "σοφός", "ς", "ΣΑΣ",
    "Москва", "собака", "КОШКА", "Ёж", "猫", "東京", "狗在草地上", "ねこ", "カタカナ", "ｶﾀｶﾅ",
    "고양이", "القط", "مرحبا", "חתול", "שָׁלוֹם", "बिल्ली", "हिन्दी", "แมว", "ქართული", "Հայ",
    "cafe\u0301", "n\u0303", "e\u0308", "a\u030a", "\u0301", "ＡＢＣ", "ａｂｃ", "ⓐⓑ", "Ⅻ",
    "ⅻ", "µm", "ℓ", "K", "Å", "Ω", "ℌ", "ℵ", "ǲ", "Ǳ", "Ĳ", "ĳ", "ŀ", "Ŀ", "ǀ", "ʼ", "ʻ",
    "ˈ", "ː", "°C", "℃", "™", "®", "©", "×", "÷", "±", "→", "♥", "★", "§", "¶", "†", "‡",
    "Ǆ", "Dž", "ǈemma", "Ꙁ", "ꟹ", "ᾼ", "ᾳ", "ΐ", "İi", "Iı", "ŞİŞLİ", "ǅungla", "ǉ",
]

EMOJI = ["🐶", "😀", "👍", "👍🏽", "👨\u200d👩\u200d👧", "🇺🇸", "❤️", "❤", "𝄞", "𐍈", "𠜎",
         "🐶🐱", "😂😂😂", "🍕", "🚌", "🏄\u200d♂️", "☕", "✈️", "⚽", "🎉", "𝐀𝐁𝐂", "𝒶", "𝔸",
         "🅰", "🆗", "🔟", "#️⃣", "1️⃣", "©️", "\U0001f9d1\u200d\U0001f4bb", "🏴\U000e0067"
         "\U000e0062\U000e0065\U000e006e\U000e0067\U000e007f", "\U0010fffd", "\U000f0000",
         "🦒", "🦓", "🐘", "🍌", "🥦"]

CONTROL_CHARS = (
    [chr(c) for c in range(0x20) if chr(c) not in "\n" + LINE_BREAKING]
    + ["\x7f", *[chr(c) for c in range(0x80, 0xA0) if chr(c) != "\x85"]]
    + ["\u200b", "\u200c", "\u200d", "\ufeff", "\u00ad", "\u00a0", "\u2060", "\u180e",
       "\u200e", "\u200f", "\u202a", "\u202c", "\u202e", "\u2066", "\u2069", "\u034f",
       "\ufffd", "\ufffc", "\ufff9", "\ufffe", "\uffff", "\ue000", "\uf8ff", "\u061c"]
    + [chr(c) for c in range(0x2000, 0x200B)]
    + ["\u3000", "\u202f", "\u205f", "\u1680", "\t\t", " \t ", "\u00a0\u00a0"]
)


def _control(rng: random.Random) -> str:
    ch = _pick(rng, CONTROL_CHARS)
    words = _pick(rng, TEMPLATES).split()
    r = rng.random()
    if r < 0.3:  # instead of a space
        i = rng.randrange(1, len(words))
        return " ".join([*words[: i - 1], words[i - 1] + ch + words[i], *words[i + 1 :]])
    if r < 0.55:  # inside a word
        i = rng.randrange(len(words))
        w = words[i]
        j = rng.randrange(len(w) + 1)
        words[i] = w[:j] + ch + w[j:]
        return " ".join(words)
    if r < 0.7:  # leading or trailing
        return ch + " ".join(words) if rng.random() < 0.5 else " ".join(words) + ch
    return " ".join(_insert_word(rng, words, ch))  # a word of its own


SPECIAL_CHARS = ["|", "~", "\\", "*", "=", "^", "#", "@", "%", "&", "+", "_"]
SPECIAL_ITEMS = [*SPECIAL_CHARS, "**", "==", "__init__", "a_b", "~~", "a|b", "||", "#1",
                 "@home", "a+b", "1+1=2", "x^2", "~5", "*bold*", "_italic_", "\\n", "a~b",
                 "a*b", "a=b", "^^^", "##", "#hashtag", "__", "***", "a\\", "~/", "|a|",
                 "=)", "+=", "<=", ">=", "!=", "a#b", "a@b", "a%b", "%d", "${x}", "`cmd`"]


def _special(rng: random.Random) -> str:
    if rng.random() < 0.5:
        return _sentence(rng, [_pick(rng, SPECIAL_CHARS)])
    return _sentence(rng, [_pick(rng, SPECIAL_ITEMS)])


def _mixed_case(rng: random.Random) -> str:
    words = _pick(rng, TEMPLATES).split()
    r = rng.random()
    if r < 0.25:
        return " ".join(words).upper()
    if r < 0.5:
        return " ".join(w.title() for w in words)
    if r < 0.75:
        return "".join(c.upper() if rng.random() < 0.5 else c for c in " ".join(words))
    item = _pick(rng, ["McDonald's", "iPhone", "NASA", "LeBron", "USA", "OK", "TV", "DVD",
                       "PhD", "eBay", "YouTube", "MacBook", "I", "DON'T", "U.S.", "CAN'T",
                       "NoBody", "A", "BMW", "X-RAY", "T-SHIRT", "ÜBER", "ÇA", "İ", "ΣΟΦΌΣ"])
    return _sentence(rng, [item], glue=False)


def _whitespace(rng: random.Random) -> str:
    words = _pick(rng, TEMPLATES).split()
    spaces = ["  ", "   ", "\t", " \t", "\u00a0", "\u3000", " \u00a0 ", "\u2003", "\u200b "]
    r = rng.random()
    if r < 0.35:
        lead = _pick(rng, ["", " ", "  ", "\t", " \t ", "\u00a0", "\u3000"])
        trail = _pick(rng, ["", " ", "   ", "\t", "\t ", "\u00a0", " \u3000"])
        return lead + " ".join(words) + trail
    if r < 0.7:
        return "".join(w + (_pick(rng, spaces) if rng.random() < 0.3 else " ") for w in words)
    return _pick(rng, ["", " ", "  ", "\t", " \t ", "\u00a0", "\u3000", "\u200b", " . ",
                       "\u00a0\u00a0\u00a0", "\t\t\t", "          "]) + " ".join(words)


def _empty(rng: random.Random) -> str:
    return _pick(rng, ["", " ", "  ", "\t", ".", ",", "!", "?", ";", ":", "-", "--", "'", "''",
                       "`", "``", '"', "...", "( )", "()", "(", ")", "[", "{", "-lrb-", "-LRB-",
                       "-RRB-", "-LCB-", "-RCB-", "-LSB-", "-RSB-", "*NL*", "\u00a0", "\u200b",
                       "\ufeff", "\u00ad", "\x00", "\x7f", ". . .", ". , ; : ! ?", "- -",
                       "a", "A", "I", "s", "'s", "n't", "the", "."])


def _long(rng: random.Random) -> str:
    r = rng.random()
    if r < 0.5:
        k = 10 + rng.randrange(150)
        parts = [_pick(rng, TEMPLATES) for _ in range(k)]
        sep = _pick(rng, [" ", ". ", ", ", " and ", "; ", " - "])
        return sep.join(parts)
    if r < 0.7:
        return _pick(rng, ["a", "x", "ab", "dog", "-", "."]) * (50 + rng.randrange(2000))
    if r < 0.85:
        return " ".join(_pick(rng, WORDS) for _ in range(100 + rng.randrange(1500)))
    # many hard items in one long caption
    return " ".join(_pick(rng, _ALL_ITEMS) for _ in range(50 + rng.randrange(300)))


def _fragment(rng: random.Random) -> str:
    k = 1 + rng.randrange(4)
    seps = [" ", " ", " ", "", "  "]
    out = _pick(rng, _ALL_ITEMS)
    for _ in range(k - 1):
        out += _pick(rng, seps) + _pick(rng, _ALL_ITEMS)
    return out


LINE_BREAK_ITEMS = [*LINE_BREAKING, "\n", "\r\n", "\n\r", "\r\r", "\n\n", " \r ", " \n ",
                    "\u2028\u2029", "\r\u2028", "\x0b\x0c", "\x85\n"]


def _line_breaks(rng: random.Random) -> str:
    words = _pick(rng, TEMPLATES).split()
    k = 1 + rng.randrange(3)
    for _ in range(k):
        ch = _pick(rng, LINE_BREAK_ITEMS)
        r = rng.random()
        if r < 0.6:  # between words, with or without the space
            i = rng.randrange(1, len(words))
            glue = ch if rng.random() < 0.6 else " " + ch
            words[i - 1 : i + 1] = [words[i - 1] + glue + words[i]]
            if len(words) < 2:
                words.append(_pick(rng, WORDS))
        elif r < 0.8:  # inside a word
            i = rng.randrange(len(words))
            j = rng.randrange(len(words[i]) + 1)
            words[i] = words[i][:j] + ch + words[i][j:]
        else:  # leading or trailing
            if rng.random() < 0.5:
                words[0] = ch + words[0]
            else:
                words[-1] = words[-1] + ch
    text = " ".join(words)
    if rng.random() < 0.3:  # with other hard items too
        text = " ".join(_glue(rng, text.split(" "), _pick(rng, _ALL_ITEMS)))
    return text


_ALL_ITEMS = sorted(
    {*CONTRACTIONS, *QUOTE_CHARS, *DASHES, *BRACKET_ITEMS, *ABBREVIATIONS, *NUMBERS,
     *CURRENCIES, *FRACTIONS, *PERCENTAGES, *URLS, *EMAILS, *HYPHENATED, *SLASHES,
     *SPECIAL_AMP, *ELLIPSES, *REPEATED_PUNCT, *EMOTICONS, *HTML_ENTITIES, *NON_ASCII_WORDS,
     *EMOJI, *CONTROL_CHARS, *SPECIAL_ITEMS}
)

# category -> (weight, generator). Weights are relative; see _allocate.
_CATEGORIES: dict[str, tuple[int, Callable[[random.Random], str]]] = {
    "contractions": (8, _in_sentence(CONTRACTIONS)),
    "quotes": (8, _quotes),
    "dashes": (6, _dashes),
    "brackets": (5, _brackets),
    "abbreviations": (8, _abbreviations),
    "numbers": (6, _in_sentence(NUMBERS)),
    "currencies": (4, _in_sentence(CURRENCIES)),
    "fractions": (3, _in_sentence(FRACTIONS)),
    "percentages": (3, _in_sentence(PERCENTAGES)),
    "urls": (3, _in_sentence(URLS, 1)),
    "emails": (2, _in_sentence(EMAILS, 1)),
    "hyphenated": (3, _in_sentence(HYPHENATED)),
    "slashes": (3, _in_sentence(SLASHES)),
    "ampersands_plus": (3, _in_sentence(SPECIAL_AMP)),
    "ellipses": (4, _mixed((_in_sentence(ELLIPSES), 3),
                           (lambda rng: _pick(rng, TEMPLATES).rstrip(".")
                            + _pick(rng, ELLIPSES), 1))),
    "repeated_punctuation": (4, _mixed((_in_sentence(REPEATED_PUNCT), 3),
                                       (lambda rng: _pick(rng, TEMPLATES).rstrip(".")
                                        + _pick(rng, REPEATED_PUNCT), 1))),
    "emoticons": (3, _in_sentence(EMOTICONS)),
    "html_entities": (3, _in_sentence(HTML_ENTITIES)),
    "non_ascii_letters": (6, _in_sentence(NON_ASCII_WORDS, 3)),
    "emoji_non_bmp": (4, _in_sentence(EMOJI, 3)),
    "control_chars": (6, _control),
    "special_chars": (4, _special),
    "mixed_case": (3, _mixed_case),
    "whitespace": (3, _whitespace),
    "empty": (1, _empty),
    "long": (1, _long),
    "fragments": (6, _fragment),
    "line_breaks": (2, _line_breaks),
}

CATEGORY_WEIGHTS = {name: w for name, (w, _) in _CATEGORIES.items()}


def _allocate(n: int) -> dict[str, int]:
    """Split ``n`` over the categories by weight (largest remainder, ties by name order)."""
    total = sum(CATEGORY_WEIGHTS.values())
    exact = {c: n * w / total for c, w in CATEGORY_WEIGHTS.items()}
    counts = {c: int(x) for c, x in exact.items()}
    rest = n - sum(counts.values())
    order = sorted(exact, key=lambda c: (-(exact[c] - counts[c]), list(exact).index(c)))
    for c in order[:rest]:
        counts[c] += 1
    return counts


def hard_captions(n: int = 24000, seed: int = 0) -> list[tuple[str, str]]:
    """``n`` (category, caption) pairs, shuffled, deterministic for ``seed``.

    Every category gets its share of ``n`` by weight (see ``CATEGORY_WEIGHTS``). Only
    category ``line_breaks`` contains characters of ``LINE_BREAKING`` or ``\\n``.
    """
    rng = random.Random(seed)
    pairs: list[tuple[str, str]] = []
    for category, count in _allocate(n).items():
        gen = _CATEGORIES[category][1]
        for _ in range(count):
            caption = gen(rng)
            if category != "line_breaks":
                for ch in LINE_BREAKING + "\n":
                    caption = caption.replace(ch, " ")
            pairs.append((category, caption))
    rng.shuffle(pairs)
    return pairs


if __name__ == "__main__":
    from collections import Counter

    corpus = hard_captions()
    for cat, count in sorted(Counter(c for c, _ in corpus).items()):
        print(f"{cat:22} {count:6}")
    print(f"{'total':22} {len(corpus):6}")
