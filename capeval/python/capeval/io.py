"""Loading and validation of MS COCO caption annotation (reference) and result files.

Two formats, as read by pycocotools / pycocoevalcap:

* references (a COCO annotation file)::

      {"images": [{"id": 42, ...}, ...],
       "annotations": [{"image_id": 42, "id": 1, "caption": "A cat."}, ...], ...}

* results (a submission)::

      [{"image_id": 42, "caption": "a cat on a mat"}, ...]

The official semantics are kept: images are scored in the order of ``images`` in the
annotation file (``COCO.getImgIds()``), each image's references are in annotation order,
and results are matched to images by ``image_id``. Captions are returned exactly as found
(tokenisation is done later).

Nothing stops at the first mistake: every problem found in a file is collected and raised
once as a :class:`CaptionFileError`, each with the item it concerns and how to fix it.
"""

from __future__ import annotations

import difflib
import json
import operator
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = [
    "CaptionFileError",
    "Problem",
    "References",
    "Results",
    "check_image_id",
    "load_references",
    "load_results",
    "match",
]

References = dict[int, list[str]]
"""image_id -> reference captions, in annotation order; the dict is in image order."""

Results = dict[int, str]
"""image_id -> the one result caption for that image."""

#: How many problems ``str(CaptionFileError)`` lists before "... and N more".
MAX_LISTED_PROBLEMS = 20
#: How many image ids a summary message lists before "...".
_MAX_IDS = 10

# The one fix that names an option: the library's keyword, and the command's flag.
_ALLOW_MISSING_FIX = "pass allow_missing=True to score only the images that have results"
_ALLOW_MISSING_CLI_FIX = "give --allow-missing to score only the images that have results"


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a caption file.

    Attributes:
        item: what is wrong, e.g. ``"annotations[17]"``, ``"results[3] (image_id 42)"``,
            ``"images"`` or ``"(file)"``.
        message: what is wrong with it.
        fix: how to fix it, in the terms of the Python API.
        cli_fix: the same fix in the terms of the ``capeval`` command, where they differ
            (it names a command-line option instead of a keyword argument); else empty.
    """

    item: str
    message: str
    fix: str
    cli_fix: str = ""

    def __str__(self) -> str:
        return self._text(self.fix)

    def cli_text(self) -> str:
        """``str(problem)`` as the ``capeval`` command says it."""
        return self._text(self.cli_fix or self.fix)

    def _text(self, fix: str) -> str:
        fix = fix if fix.endswith(("?", "!", ".")) else fix + "."
        return f"{self.item}: {self.message.rstrip('.')}. Fix: {fix}"


class CaptionFileError(ValueError):
    """A references or results file (or object) that cannot be scored as it is.

    Attributes:
        source: the file path as given, or ``"<references>"`` / ``"<results>"`` for bytes
            and already-parsed JSON.
        problems: every problem found, in file order.

    ``str()`` lists the problems (the first :data:`MAX_LISTED_PROBLEMS`, then
    "... and N more"), one a line, each as ``SOURCE: ITEM: MESSAGE. Fix: FIX.``
    """

    def __init__(self, source: str, problems: Sequence[Problem]) -> None:
        super().__init__(source, list(problems))
        self.source: str = source
        self.problems: list[Problem] = list(problems)

    def __str__(self) -> str:
        return self._text(Problem.__str__)

    def cli_text(self) -> str:
        """``str(error)`` as the ``capeval`` command says it (its options, not keywords)."""
        return self._text(Problem.cli_text)

    def _text(self, problem_text) -> str:
        n = len(self.problems)
        lines = [f"{n} problem{'' if n == 1 else 's'} in {self.source}:"]
        lines += [f"  {self.source}: {problem_text(p)}"
                  for p in self.problems[:MAX_LISTED_PROBLEMS]]
        if n > MAX_LISTED_PROBLEMS:
            lines.append(f"  ... and {n - MAX_LISTED_PROBLEMS} more")
        return "\n".join(lines)


# --------------------------------------------------------------------------------------
# Reading and parsing


def _source_name(source: str | os.PathLike[str]) -> str:
    name = os.fspath(source)
    if isinstance(name, bytes):  # os.PathLike[bytes]
        name = os.fsdecode(name)
    if len(name) > 200:  # most likely JSON text passed by mistake
        name = name[:80] + "..."
    return name


def _read_file(path: str | os.PathLike[str], source: str) -> bytes:
    try:
        with open(path, "rb") as f:
            return f.read()
    except FileNotFoundError:
        raw = os.fspath(path)
        raw = os.fsdecode(raw) if isinstance(raw, bytes) else raw
        if raw.lstrip()[:1] in ("{", "["):
            fix = ("this looks like JSON text, not a path: pass it as bytes (text.encode()) or "
                   "parsed (json.loads(text))")
        else:
            fix = "check the path"
            if not os.path.isabs(raw):
                fix += f" (relative paths are from {os.getcwd()!r})"
            parent = os.path.dirname(os.path.abspath(raw))
            try:
                names = [n for n in os.listdir(parent) if n.endswith((".json", ".JSON"))]
            except OSError:
                names = []
            close = difflib.get_close_matches(os.path.basename(raw), names, n=3, cutoff=0.6)
            if close:
                fix += "; did you mean " + " or ".join(
                    repr(os.path.join(os.path.dirname(raw), c)) for c in close) + "?"
        raise CaptionFileError(source, [Problem("(file)", "file not found", fix)]) from None
    except IsADirectoryError:
        try:
            inside = sorted(n for n in os.listdir(path) if n.endswith(".json"))[:5]
        except OSError:
            inside = []
        fix = "pass the JSON file itself"
        if inside:
            fix += " (this directory holds " + ", ".join(inside) + ")"
        raise CaptionFileError(source, [Problem("(file)", "is a directory", fix)]) from None
    except PermissionError:
        raise CaptionFileError(source, [Problem(
            "(file)", "permission denied", "make the file readable (chmod +r)")]) from None
    except OSError as e:
        raise CaptionFileError(source, [Problem(
            "(file)", f"cannot be read: {e.strerror or e}", "check the path and the file")]
        ) from None


def _utf16_hint(data: bytes) -> str | None:
    if data.startswith((b"\xff\xfe\x00\x00", b"\x00\x00\xfe\xff")):
        return "UTF-32"
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        return "UTF-16"
    head = data[:4]
    if len(head) == 4 and b"\x00" in head:
        return "UTF-32" if head.count(b"\x00") == 3 else "UTF-16"
    return None


def _json_hint(text: str, e: json.JSONDecodeError) -> str:
    pos = e.pos
    char = text[pos:pos + 1]
    before = text[:pos].rstrip()[-1:]
    if e.msg.startswith("Extra data"):
        if text.lstrip().startswith("{") and "\n" in text[:pos]:
            return ("this looks like JSON Lines (one object per line); write a single JSON "
                    "list instead: [ {...}, {...} ] (json.dump of the whole list)")
        return "remove what follows the end of the JSON value, or wrap all values in one list"
    if pos >= len(text.rstrip()):
        return ("the JSON ends early, so the file is probably truncated (not fully written or "
                "uploaded): write it again")
    if char in "}]" and before == ",":
        return "remove the trailing comma before it (JSON does not allow one)"
    if char == "'" or text.startswith(("None", "True", "False"), pos):
        return ("JSON needs double quotes, null, true and false: this looks like Python's "
                "repr/print of the data; write the file with json.dump instead")
    if text.startswith(("NaN", "Infinity"), pos):
        return "replace it with a number or null"
    return "correct the JSON syntax there (python -m json.tool FILE shows the same error)"


def _parse(data: bytes, source: str) -> Any:
    if not data.strip():
        what = "empty (0 bytes)" if not data else f"blank ({len(data)} bytes of whitespace)"
        raise CaptionFileError(source, [Problem(
            "(file)", f"the file is {what}",
            "write the file again; it was probably not written completely")])
    if data[:2] == b"\x1f\x8b":
        raise CaptionFileError(source, [Problem(
            "(file)", "the file is gzip-compressed, not JSON",
            "decompress it first (gunzip)")])
    wide = _utf16_hint(data)
    if wide:
        raise CaptionFileError(source, [Problem(
            "(file)", f"not UTF-8: the file looks {wide}-encoded (byte offset 0)",
            "save the file as UTF-8")])
    if data.startswith(b"\xef\xbb\xbf"):  # a UTF-8 byte-order mark is harmless
        data = data[3:]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        col = e.start - (data.rfind(b"\n", 0, e.start) + 1) + 1
        bad = data[e.start:e.start + 1].hex()
        raise CaptionFileError(source, [Problem(
            "(file)",
            f"not valid UTF-8 at byte offset {e.start} (line {line}, byte {col} of the line: "
            f"0x{bad}, {e.reason})",
            "save the file as UTF-8 (e.g. iconv -f latin1 -t utf-8, or open(..., "
            "encoding='utf-8') when writing it)")]) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        near = text[max(0, e.pos - 30):e.pos + 30].replace("\n", " ")
        raise CaptionFileError(source, [Problem(
            "(file)",
            f"invalid JSON at line {e.lineno}, column {e.colno}: {e.msg} (near {near!r})",
            _json_hint(text, e))]) from None
    except RecursionError:
        raise CaptionFileError(source, [Problem(
            "(file)", "invalid JSON: nested too deeply",
            "this is not a caption file; check you passed the right one")]) from None


def _load(source: Any, default_name: str) -> tuple[Any, str]:
    """Turn a path, bytes or parsed JSON into (parsed JSON, source name)."""
    if isinstance(source, (str, os.PathLike)):
        name = _source_name(source)
        return _parse(_read_file(source, name), name), name
    if isinstance(source, (bytes, bytearray, memoryview)):
        return _parse(bytes(source), default_name), default_name
    return source, default_name


# --------------------------------------------------------------------------------------
# Validation helpers


def _describe(value: Any) -> str:
    """Say what a JSON value is, for 'found ...' messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if isinstance(value, str):
        shown = value if len(value) <= 40 else value[:37] + "..."
        return f"the string {json.dumps(shown)}"
    if isinstance(value, Mapping):
        keys = list(value.keys())
        if not keys:
            return "an empty object"
        shown = ", ".join(json.dumps(str(k)) for k in keys[:6])
        return f"an object with keys {shown}{', ...' if len(keys) > 6 else ''}"
    if isinstance(value, Sequence):
        n = len(value)
        return f"a list of {n} item{'' if n == 1 else 's'}" if n else "an empty list"
    return f"a {type(value).__name__}"


def _int_problem(value: Any, key: str) -> tuple[str, str]:
    """(message, fix) for an id that is not an integer."""
    if isinstance(value, bool):
        return (f'"{key}" is {_describe(value)}, not an integer',
                f'give the integer image id, e.g. "{key}": 42')
    if isinstance(value, str):
        digits = value.strip()
        if re.fullmatch(r"-?[0-9]+", digits):
            return (f'"{key}" is the string {json.dumps(value)}, not an integer',
                    f'write it as a JSON number without quotes: "{key}": {int(digits)}')
    if isinstance(value, float) and value.is_integer():
        return (f'"{key}" is the number {value!r}, not an integer',
                f'write it without a decimal point or exponent: "{key}": {int(value)}')
    return (f'"{key}" is {_describe(value)}, not an integer',
            f'give the integer image id, e.g. "{key}": 42')


def _as_int(value: Any) -> int | None:
    """The id as an int (ints and numpy-style integers), or None if it is not an integer."""
    if type(value) is int:
        return value
    if isinstance(value, bool):
        return None
    try:
        return operator.index(value)
    except TypeError:
        return None


def check_image_id(value: Any, where: str) -> int:
    """`value` as an integer image id (ints and numpy-style integers), else a one-line
    TypeError saying `where` it was found. Bools are refused: `True == 1` in Python, so a
    stray `True` would silently stand for image 1."""
    iid = _as_int(value)
    if iid is None:
        if isinstance(value, bool):
            raise TypeError(f"{where}: image id {value!r} is a bool, not an integer (True == 1 "
                            "in Python, so it would silently stand for image 1). Fix: give "
                            "the image's integer id")
        raise TypeError(f"{where}: image id {value!r} is {kind_of(value)}, not an integer. "
                        "Fix: give the image's integer id, e.g. 42")
    return iid


def kind_of(value: Any) -> str:
    """`value`'s type with its article: "a str", "an int", "None"."""
    if value is None:
        return "None"
    name = type(value).__name__
    return f"{'an' if name[0] in 'aeiouAEIOU' else 'a'} {name}"


_ID_ALIASES = ("imageid", "imageId", "img_id", "imgId", "image", "id")
_CAPTION_ALIASES = ("captions", "text", "sentence", "sent", "raw", "prediction", "pred",
                    "hypothesis", "output", "generated")


def _missing_fix(item: Mapping, key: str, aliases: Sequence[str], default: str) -> str:
    for alias in aliases:
        if alias in item:
            return f'rename "{alias}" to "{key}" (the key must be exactly "{key}")'
    return default


def _id_and_caption(
    entry: Mapping[str, Any],
    label: str,
    id_aliases: Sequence[str],
    kind: str,
    caption_kind: str,
    problems: list[Problem],
) -> tuple[int | None, str | None, str]:
    """The image id and caption of one annotation or result, each None when unusable
    (with the problem recorded), and the item name to report it under."""
    raw_id = entry.get("image_id")
    iid = _as_int(raw_id)
    item = label if iid is None else f"{label} (image_id {iid})"
    if iid is None:
        if "image_id" not in entry:
            fix = _missing_fix(entry, "image_id", id_aliases,
                               f"give every {kind} the integer id of its image: "
                               '"image_id": 42')
            problems.append(Problem(item, '"image_id" is missing', fix))
        else:
            message, fix = _int_problem(raw_id, "image_id")
            problems.append(Problem(item, message, fix))
    caption = entry.get("caption")
    if not isinstance(caption, str):
        message, fix = _caption_problem(entry, caption, caption_kind)
        problems.append(Problem(item, message, fix))
        caption = None
    return iid, caption, item


def _caption_problem(item: Mapping, value: Any, what: str) -> tuple[str, str]:
    if value is None and "caption" not in item:
        return ('"caption" is missing',
                _missing_fix(item, "caption", _CAPTION_ALIASES,
                             f'add the {what} as a string: "caption": "a cat on a mat"'))
    if isinstance(value, Sequence) and not isinstance(value, str) and value and all(
            isinstance(v, str) for v in value):
        n = len(value)
        return (f'"caption" is a list of {n} string{"" if n == 1 else "s"}, not a string',
                f"give exactly one string per {'result' if what == 'caption' else 'annotation'}"
                f"{' (one result per image)' if what == 'caption' else ''}")
    return (f'"caption" is {_describe(value)}, not a string',
            f'give the {what} as a string: "caption": "a cat on a mat"')


def _looks_like_results(value: Any) -> bool:
    if not isinstance(value, Sequence) or isinstance(value, (str, bytes)) or not value:
        return False
    head = value[:5]
    return all(isinstance(v, Mapping) and "image_id" in v for v in head)


def _ids_text(ids: Sequence[int]) -> str:
    shown = ", ".join(str(i) for i in ids[:_MAX_IDS])
    return shown + (f", ... ({len(ids) - _MAX_IDS} more)" if len(ids) > _MAX_IDS else "")


# --------------------------------------------------------------------------------------
# References


def load_references(source: str | os.PathLike[str] | Mapping[str, Any] | bytes) -> References:
    """Load and check a COCO caption annotation file: the references.

    Args:
        source: a path to the JSON file; raw bytes of it (e.g. an upload); the parsed JSON
            object; or a pycocotools ``COCO`` object (anything whose ``.dataset`` is a dict).

    Returns:
        ``image_id -> [caption, ...]`` with images in the order of ``images`` in the file
        (as ``COCO.getImgIds()``) and each image's captions in annotation order, unchanged.

    Raises:
        CaptionFileError: listing every problem found (not just the first).
        TypeError: if ``source`` is none of the accepted kinds.
    """
    dataset = getattr(source, "dataset", None)
    if isinstance(dataset, Mapping) and not isinstance(source, (Mapping, str, bytes)):
        source = dataset
    elif source is None or not isinstance(
            source, (str, os.PathLike, bytes, bytearray, memoryview, Mapping, Sequence)):
        raise TypeError(
            "load_references() takes a path, bytes, the parsed JSON object or a pycocotools "
            f"COCO object, not {type(source).__name__}")
    data, name = _load(source, "<references>")
    problems: list[Problem] = []

    if not isinstance(data, Mapping):
        if _looks_like_results(data):
            message = (f"the top level is {_describe(data)} with image_id and caption: this "
                       "looks like a results file, not a COCO annotation file")
            fix = ("did you swap the references and the results? Pass the COCO annotation file "
                   "(e.g. captions_val2014.json) as references and your list as results")
        else:
            message = (f"the top level is {_describe(data)}; a COCO annotation file is an object "
                       'with "images" and "annotations" lists')
            fix = ('pass a COCO caption annotation file: {"images": [{"id": 42}], '
                   '"annotations": [{"image_id": 42, "id": 1, "caption": "..."}]}')
        raise CaptionFileError(name, [Problem("(top level)", message, fix)])

    images = data.get("images")
    annotations = data.get("annotations")
    image_list_ok = isinstance(images, list) or (
        isinstance(images, Sequence) and not isinstance(images, (str, bytes)))
    ann_list_ok = isinstance(annotations, list) or (
        isinstance(annotations, Sequence) and not isinstance(annotations, (str, bytes)))

    if "images" not in data:
        problems.append(Problem(
            "images", f'the "images" list is missing (found {_describe(data)})',
            'add "images": [{"id": 42}, ...] listing every image to score, in order'))
    elif not image_list_ok:
        problems.append(Problem(
            "images", f'"images" is {_describe(images)}, not a list',
            'make "images" a list of objects: [{"id": 42}, ...]'))
    if "annotations" not in data:
        fix = 'add "annotations": [{"image_id": 42, "id": 1, "caption": "..."}, ...]'
        if isinstance(data.get("results"), list) or _looks_like_results(data.get("images")):
            fix += " (did you swap the references and the results?)"
        problems.append(Problem(
            "annotations", f'the "annotations" list is missing (found {_describe(data)})', fix))
    elif not ann_list_ok:
        problems.append(Problem(
            "annotations", f'"annotations" is {_describe(annotations)}, not a list',
            'make "annotations" a list of {"image_id": ..., "caption": ...} objects'))

    refs: References = {}
    first_index: dict[int, int] = {}
    if image_list_ok:
        if not images:
            problems.append(Problem(
                "images", '"images" is empty: there are no images to score',
                'list the images to score in "images": [{"id": 42}, ...]'))
        for i, img in enumerate(images):
            if type(img) is dict or isinstance(img, Mapping):
                iid = _as_int(img.get("id"))
                if iid is not None:
                    if iid in first_index:
                        problems.append(Problem(
                            f"images[{i}] (id {iid})",
                            f"duplicate image id {iid}: images[{first_index[iid]}] has it too",
                            "list each image once in \"images\""))
                    else:
                        first_index[iid] = i
                        refs[iid] = []
                    continue
                if "id" not in img:
                    fix = _missing_fix(img, "id", ("image_id", "imageId", "img_id"),
                                       'give every image its integer id: {"id": 42}')
                    problems.append(Problem(f"images[{i}]", '"id" is missing', fix))
                else:
                    message, fix = _int_problem(img["id"], "id")
                    problems.append(Problem(f"images[{i}]", message, fix))
            else:
                problems.append(Problem(
                    f"images[{i}]", f"is {_describe(img)}, not an object",
                    'make every image an object: {"id": 42}'))

    if ann_list_ok:
        if not annotations and image_list_ok and images:
            problems.append(Problem(
                "annotations",
                '"annotations" is empty: there are no reference captions (an image-info '
                "file such as image_info_test2014.json has none)",
                "use the caption annotation file of the split (e.g. captions_val2014.json)"))
        instances = bool(annotations) and isinstance(annotations[0], Mapping) and (
            "caption" not in annotations[0]) and any(
                k in annotations[0] for k in ("bbox", "segmentation", "keypoints"))
        if instances:
            problems.append(Problem(
                "annotations",
                "these are object instance annotations (bbox/segmentation), not captions",
                "use the caption annotation file (captions_*.json), not instances_*.json"))
        else:
            refs_get = refs.get
            for i, ann in enumerate(annotations):
                if type(ann) is dict:  # fast path: a well-formed annotation
                    iid = ann.get("image_id")
                    caption = ann.get("caption")
                    if type(iid) is int and type(caption) is str:
                        captions = refs_get(iid)
                        if captions is not None:
                            captions.append(caption)
                            continue
                if type(ann) is not dict and not isinstance(ann, Mapping):
                    problems.append(Problem(
                        f"annotations[{i}]", f"is {_describe(ann)}, not an object",
                        'make every annotation an object: '
                        '{"image_id": 42, "id": 1, "caption": "..."}'))
                    continue
                iid, caption, item = _id_and_caption(
                    ann, f"annotations[{i}]", ("imageid", "imageId", "img_id", "imgId", "image"),
                    "annotation", "reference caption", problems)
                if iid is None or caption is None:
                    continue
                captions = refs.get(iid)
                if captions is not None:
                    captions.append(caption)
                elif image_list_ok:
                    problems.append(Problem(
                        item, f'image_id {iid} is not in "images"',
                        f'add {{"id": {iid}}} to "images", or correct this annotation\'s '
                        "image_id"))

    if image_list_ok and ann_list_ok and annotations and not any(
            p.item == "annotations" for p in problems):
        for iid, captions in refs.items():
            if not captions:
                problems.append(Problem(
                    f"images[{first_index[iid]}] (id {iid})",
                    f"image {iid} has no reference captions (no annotation has its image_id)",
                    'add its captions to "annotations", or remove it from "images"'))

    if problems:
        raise CaptionFileError(name, problems)
    return refs


# --------------------------------------------------------------------------------------
# Results


def load_results(source: str | os.PathLike[str] | Sequence[Any] | bytes) -> Results:
    """Load and check a COCO caption results file: one caption per image.

    Args:
        source: a path to the JSON file; raw bytes of it (e.g. an upload); or the parsed
            JSON list. Keys other than ``image_id`` and ``caption`` are ignored.

    Returns:
        ``image_id -> caption`` in file order, captions unchanged.

    Raises:
        CaptionFileError: listing every problem found (not just the first), e.g. two results
            for one image, a missing or non-integer ``image_id``, a missing caption.
        TypeError: if ``source`` is none of the accepted kinds.
    """
    if source is None or not isinstance(
            source, (str, os.PathLike, bytes, bytearray, memoryview, Mapping, Sequence)):
        raise TypeError("load_results() takes a path, bytes or the parsed JSON list, not "
                        f"{type(source).__name__}")
    data, name = _load(source, "<results>")

    if isinstance(data, (str, bytes)) or not isinstance(data, Sequence):
        if isinstance(data, Mapping) and ("annotations" in data or "images" in data):
            message = (f"the top level is {_describe(data)}: this looks like a COCO annotation "
                       "(references) file, not a results list")
            fix = ("did you swap the references and the results? Pass your results as a list "
                   '[{"image_id": 42, "caption": "..."}, ...]')
        elif isinstance(data, Mapping) and data and all(
                isinstance(v, str) for v in list(data.values())[:20]):
            message = (f"the top level is {_describe(data)}: a mapping, but results must be "
                       "a list")
            fix = ('write a list of objects instead: [{"image_id": 42, "caption": "..."}, ...] '
                   '(e.g. [{"image_id": int(k), "caption": v} for k, v in d.items()])')
        else:
            message = f"the top level is {_describe(data)}, but results must be a list"
            fix = 'write a list of objects: [{"image_id": 42, "caption": "..."}, ...]'
        raise CaptionFileError(name, [Problem("(top level)", message, fix)])

    if not data:
        raise CaptionFileError(name, [Problem(
            "(top level)", "the results list is empty: there are no results at all",
            'add one {"image_id": ..., "caption": ...} object per image to score')])

    problems: list[Problem] = []
    results: Results = {}
    first_index: dict[int, int] = {}
    for i, res in enumerate(data):
        if type(res) is dict:  # fast path: a well-formed result
            iid = res.get("image_id")
            caption = res.get("caption")
            if type(iid) is int and type(caption) is str and iid not in first_index:
                first_index[iid] = i
                results[iid] = caption
                continue
        if type(res) is not dict and not isinstance(res, Mapping):
            problems.append(Problem(
                f"results[{i}]", f"is {_describe(res)}, not an object",
                'make every result an object: {"image_id": 42, "caption": "..."}'))
            continue
        iid, caption, item = _id_and_caption(
            res, f"results[{i}]", _ID_ALIASES, "result", "caption", problems)
        if iid is None or caption is None:
            continue
        if iid in first_index:
            problems.append(Problem(
                item,
                f"a second result for image {iid} (results[{first_index[iid]}] is the first)",
                "keep exactly one result per image (COCO scores one caption per image)"))
            continue
        first_index[iid] = i
        results[iid] = caption

    if problems:
        raise CaptionFileError(name, problems)
    return results


# --------------------------------------------------------------------------------------
# Matching


def match(
    references: References,
    results: Results,
    *,
    allow_missing: bool = False,
    references_source: str = "<references>",
    results_source: str = "<results>",
) -> list[int]:
    """The image ids to score: those of the references that have a result, in reference order.

    As in pycocoevalcap, every result must be for an image of the references. By default
    every reference image must also have a result (scoring all of ``COCO.getImgIds()``);
    with ``allow_missing=True`` only the images that have a result are scored (as the
    official demo does with ``cocoEval.params['image_id'] = cocoRes.getImgIds()``).

    Args:
        references: from :func:`load_references`.
        results: from :func:`load_results`.
        allow_missing: score only the images that have results instead of failing.
        references_source, results_source: names of the two files, for the messages.

    Returns:
        The image ids to score, in the order of the references.

    Raises:
        CaptionFileError: (with ``source`` = ``results_source``) listing every problem.
    """
    problems: list[Problem] = []
    if not results:
        raise CaptionFileError(results_source, [Problem(
            "(top level)", "there are no results at all",
            'add one {"image_id": ..., "caption": ...} object per image to score')])

    unknown = [iid for iid in results if iid not in references]
    if unknown:
        if len(unknown) == len(results):
            message = (f"none of the {len(results)} results is for an image in "
                       f"{references_source} (image ids {_ids_text(unknown)})")
            fix = ("check that the references are the annotation file of the split you "
                   "captioned (e.g. val2014 vs test2014)")
        else:
            n = len(unknown)
            message = (f"{n} result{' is' if n == 1 else 's are'} for image"
                       f"{'' if n == 1 else 's'} not in {references_source}: image id"
                       f"{'' if n == 1 else 's'} {_ids_text(unknown)}")
            fix = ("remove them, or check that the references are the annotation file of the "
                   "split you captioned")
        problems.append(Problem("results", message, fix))

    ids = [iid for iid in references if iid in results]
    if not allow_missing and len(ids) < len(references):
        missing = [iid for iid in references if iid not in results]
        n = len(missing)
        problems.append(Problem(
            "results",
            f"{n} of the {len(references)} images in {references_source} "
            f"{'has' if n == 1 else 'have'} no result: image id{'' if n == 1 else 's'} "
            f"{_ids_text(missing)}",
            f"add a result for {'it' if n == 1 else 'each'}, or {_ALLOW_MISSING_FIX}",
            f"add a result for {'it' if n == 1 else 'each'}, or {_ALLOW_MISSING_CLI_FIX}"))

    if problems:
        raise CaptionFileError(results_source, problems)
    return ids
