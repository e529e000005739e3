"""What a caption must be, and what makes the organiser look at it twice.

The instructions are those of MS COCO (Chen et al. 2015, Section 2). The checks that a
machine can make are of two kinds: `problems` refuse a caption (too few words, the
"There is" opening, empty, a duplicate of another caption of the image) and the page
shows why; `flags` accept it and put it on the organiser's review list (a capitalised
word inside the sentence may be a proper name, quotation marks may be what someone
says, "will" or "was going to" may be the future or the past). The annotator page runs
the same problem checks in the browser (static/annotate.js) before it sends anything.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass

#: The instructions shown with every image (Chen et al. 2015, Section 2).
INSTRUCTIONS = (
    "Describe all the important parts of the scene.\n"
    'Do not start the sentences with "There is".\n'
    "Do not describe unimportant details.\n"
    "Do not describe things that might have happened in the future or past.\n"
    "Do not describe what a person might say.\n"
    "Do not give people proper names.\n"
    "The sentences should contain at least 8 words."
)
MIN_WORDS = 8

WORD = re.compile(r"[A-Za-z0-9]+(?:['’][A-Za-z]+)?")
THERE_IS = re.compile(r"^\W*there\s*(?:is|are|'s|’s)\b", re.IGNORECASE)
QUOTES = re.compile(r"[\"“”«»]")
TENSE = re.compile(r"\b(?:will|going to|about to|was|were|had|used to)\b", re.IGNORECASE)
#: Capitalised words that are not names even inside a sentence.
NOT_NAMES = frozenset({"I", "TV", "OK"})


@dataclass(frozen=True)
class Problem:
    rule: str  # "empty", "min_words", "there_is", "duplicate"
    message: str


def words(caption: str) -> list[str]:
    return WORD.findall(caption)


def normalised(caption: str) -> str:
    """Lower case, words only: what two captions must differ in."""
    return " ".join(w.lower() for w in words(caption))


def problems(caption: str, *, min_words: int = MIN_WORDS,
             others: Iterable[str] = ()) -> list[Problem]:
    """Why `caption` cannot be accepted (empty list: it can). `others`: the image's
    other captions, which it must not repeat."""
    text = caption.strip()
    if not text:
        return [Problem("empty", "Write a caption before saving.")]
    found = []
    count = len(words(text))
    if count < min_words:
        found.append(Problem("min_words", f"Use at least {min_words} words "
                                          f"(this caption has {count})."))
    if THERE_IS.match(text):
        found.append(Problem("there_is", 'Do not start with "There is" or "There are": '
                                         "say what is there, e.g. \"A dog lies on a sofa\"."))
    key = normalised(text)
    if key and any(normalised(other) == key for other in others):
        found.append(Problem("duplicate", "This image already has this caption; "
                                          "describe it in your own words."))
    return found


def flags(caption: str) -> list[str]:
    """Soft checks for the organiser's review list (the caption is accepted)."""
    found = []
    inner = words(caption)[1:]
    if any(w[0].isupper() and w not in NOT_NAMES and not w.isupper() for w in inner):
        found.append("possible proper name")
    if QUOTES.search(caption):
        found.append("quotation: what someone says?")
    if TENSE.search(caption):
        found.append("future or past?")
    return found
