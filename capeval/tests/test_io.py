"""Tests of capeval.io: loading and checking COCO caption references and results."""

from __future__ import annotations

import json
import os
import pickle
import re
from pathlib import Path

import pytest

from capeval.io import (
    CaptionFileError,
    Problem,
    check_image_id,
    load_references,
    load_results,
    match,
)

REPO = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("CAPEVAL_COCO_DATA") or REPO.parent / "shared" / "data" / "coco-val2014")
VAL2014 = DATA / "captions_val2014.json"
needs_data = pytest.mark.skipif(not VAL2014.is_file(), reason=f"COCO val2014 data not in {DATA}")

REFS = {
    "info": {"description": "tiny"},
    "images": [{"id": 3}, {"id": 1}, {"id": 2}],
    "annotations": [
        {"image_id": 1, "id": 10, "caption": "A cat."},
        {"image_id": 3, "id": 11, "caption": "  A dog,  running "},
        {"image_id": 1, "id": 12, "caption": "Un chat\u00e9 \u2014 sur le tapis"},
        {"image_id": 2, "id": 13, "caption": "A bird."},
    ],
    "licenses": [],
}
RESULTS = [
    {"image_id": 2, "caption": "a bird", "score": 0.5},
    {"image_id": 3, "caption": "a dog"},
    {"image_id": 1, "caption": "a cat"},
]


def write(tmp_path: Path, name: str, content: object) -> Path:
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif isinstance(content, str):
        path.write_text(content, encoding="utf-8")
    else:
        path.write_text(json.dumps(content, indent=1), encoding="utf-8")
    return path


def only_problem(err: pytest.ExceptionInfo[CaptionFileError]) -> Problem:
    assert len(err.value.problems) == 1, str(err.value)
    return err.value.problems[0]


def check(err: pytest.ExceptionInfo[CaptionFileError], source: object, item: str,
          message: str, fix: str) -> Problem:
    """The error is from `source` and has a problem with exactly `item` whose message and
    fix contain the given fragments; str() names the source, the item and the fix."""
    exc = err.value
    assert exc.source == str(source)
    matching = [p for p in exc.problems if p.item == item]
    assert matching, f"no problem for {item!r} in {exc.problems}"
    problem = matching[0]
    assert message in problem.message, problem
    assert fix in problem.fix, problem
    text = str(exc)
    assert f"{source}: {item}: " in text
    assert fix in text
    return problem


# ------------------------------------------------------------------------------------------
# Happy paths


def test_references_in_image_order_with_captions_unchanged() -> None:
    refs = load_references(REFS)
    assert list(refs) == [3, 1, 2]
    assert refs == {
        3: ["  A dog,  running "],
        1: ["A cat.", "Un chat\u00e9 \u2014 sur le tapis"],
        2: ["A bird."],
    }


def test_results_ignore_extra_keys() -> None:
    assert load_results(RESULTS) == {2: "a bird", 3: "a dog", 1: "a cat"}


def test_match_is_in_reference_order() -> None:
    assert match(load_references(REFS), load_results(RESULTS)) == [3, 1, 2]


def test_path_bytes_and_parsed_inputs_agree(tmp_path: Path) -> None:
    ref_path = write(tmp_path, "refs.json", REFS)
    res_path = write(tmp_path, "res.json", RESULTS)
    expected_refs, expected_res = load_references(REFS), load_results(RESULTS)
    raw_refs, raw_res = ref_path.read_bytes(), res_path.read_bytes()
    for source in (ref_path, str(ref_path), raw_refs, bytearray(raw_refs), memoryview(raw_refs)):
        assert load_references(source) == expected_refs
    for source in (res_path, str(res_path), raw_res, bytearray(raw_res)):
        assert load_results(source) == expected_res


def test_utf8_bom_is_accepted() -> None:
    assert load_results(b"\xef\xbb\xbf" + json.dumps(RESULTS).encode()) == load_results(RESULTS)


def test_pycocotools_like_object() -> None:
    class FakeCOCO:
        def __init__(self, dataset: dict) -> None:
            self.dataset = dataset

    assert load_references(FakeCOCO(REFS)) == load_references(REFS)


def test_numpy_like_integer_ids() -> None:
    class Int64:
        def __init__(self, v: int) -> None:
            self.v = v

        def __index__(self) -> int:
            return self.v

    assert load_results([{"image_id": Int64(7), "caption": "x"}]) == {7: "x"}


def test_wrong_python_type_is_a_type_error() -> None:
    with pytest.raises(TypeError, match="load_references"):
        load_references(None)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="load_results"):
        load_results(3.5)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------------
# Whole-file problems


def test_file_not_found(tmp_path: Path) -> None:
    write(tmp_path, "results.json", RESULTS)
    missing = tmp_path / "resuls.json"
    with pytest.raises(CaptionFileError) as err:
        load_results(missing)
    problem = check(err, missing, "(file)", "file not found", "check the path")
    assert "results.json" in problem.fix  # suggests the near name
    assert isinstance(err.value, ValueError)


def test_json_text_passed_as_path() -> None:
    with pytest.raises(CaptionFileError) as err:
        load_results('[{"image_id": 1, "caption": "x"}]')
    assert "pass it as bytes" in only_problem(err).fix


def test_directory(tmp_path: Path) -> None:
    with pytest.raises(CaptionFileError) as err:
        load_references(tmp_path)
    check(err, tmp_path, "(file)", "is a directory", "pass the JSON file itself")


def test_empty_file(tmp_path: Path) -> None:
    path = write(tmp_path, "empty.json", b"")
    with pytest.raises(CaptionFileError) as err:
        load_results(path)
    check(err, path, "(file)", "empty (0 bytes)", "write the file again")
    with pytest.raises(CaptionFileError) as err:
        load_references(b" \n\t")
    check(err, "<references>", "(file)", "blank", "write the file again")


def test_invalid_json_has_line_and_column(tmp_path: Path) -> None:
    path = write(tmp_path, "res.json",
                 '[\n  {"image_id": 1, "caption": "a"},\n  {"image_id": 2 "caption": "b"}\n]\n')
    with pytest.raises(CaptionFileError) as err:
        load_results(path)
    check(err, path, "(file)", "invalid JSON at line 3, column 18: Expecting ',' delimiter",
          "correct the JSON syntax")


@pytest.mark.parametrize(("text", "fix"), [
    ('[{"image_id": 1, "caption": "a"},]', "trailing comma"),
    ('[{"image_id": 1, "caption": "a"}', "truncated"),
    ('{"image_id": 1, "caption": "a"}\n{"image_id": 2, "caption": "b"}\n', "JSON Lines"),
    ("[{'image_id': 1, 'caption': 'a'}]", "json.dump"),
])
def test_invalid_json_hints(text: str, fix: str) -> None:
    with pytest.raises(CaptionFileError) as err:
        load_results(text.encode())
    check(err, "<results>", "(file)", "invalid JSON at line", fix)


def test_not_utf8_bytes_gives_byte_offset() -> None:
    data = b'[{"image_id": 1, "caption": "caf\xe9"}]'
    offset = data.index(b"\xe9")
    with pytest.raises(CaptionFileError) as err:
        load_results(data)
    check(err, "<results>", "(file)", f"not valid UTF-8 at byte offset {offset}",
          "save the file as UTF-8")


def test_not_utf8_file(tmp_path: Path) -> None:
    path = write(tmp_path, "refs.json",
                 json.dumps(REFS, indent=1).replace("Un chat\\u00e9", "Un chat\u00e9")
                 .encode("latin-1", errors="replace"))
    with pytest.raises(CaptionFileError) as err:
        load_references(path)
    check(err, path, "(file)", "not valid UTF-8 at byte offset", "save the file as UTF-8")
    assert "line " in only_problem(err).message


def test_utf16_file(tmp_path: Path) -> None:
    path = write(tmp_path, "res.json", json.dumps(RESULTS).encode("utf-16"))
    with pytest.raises(CaptionFileError) as err:
        load_results(path)
    check(err, path, "(file)", "UTF-16", "save the file as UTF-8")


# ------------------------------------------------------------------------------------------
# Wrong top level


def test_results_given_as_references_hints_swap(tmp_path: Path) -> None:
    path = write(tmp_path, "res.json", RESULTS)
    with pytest.raises(CaptionFileError) as err:
        load_references(path)
    check(err, path, "(top level)", "looks like a results file",
          "did you swap the references and the results?")


def test_references_given_as_results_hints_swap(tmp_path: Path) -> None:
    path = write(tmp_path, "refs.json", REFS)
    with pytest.raises(CaptionFileError) as err:
        load_results(path)
    check(err, path, "(top level)", "looks like a COCO annotation",
          "did you swap the references and the results?")


def test_references_top_level_not_an_object() -> None:
    with pytest.raises(CaptionFileError) as err:
        load_references(b'"captions"')
    check(err, "<references>", "(top level)", 'the top level is the string "captions"',
          "pass a COCO caption annotation file")


def test_references_missing_and_wrong_keys() -> None:
    with pytest.raises(CaptionFileError) as err:
        load_references({"images": {"id": 1}})
    check(err, "<references>", "images", 'is an object with keys "id", not a list',
          'make "images" a list')
    check(err, "<references>", "annotations", 'the "annotations" list is missing',
          'add "annotations"')
    with pytest.raises(CaptionFileError) as err:
        load_references({"annotations": REFS["annotations"]})
    check(err, "<references>", "images", 'the "images" list is missing', 'add "images"')


def test_references_without_annotations_or_images() -> None:
    with pytest.raises(CaptionFileError) as err:
        load_references({"images": [{"id": 1}], "annotations": []})
    check(err, "<references>", "annotations", '"annotations" is empty',
          "caption annotation file")
    with pytest.raises(CaptionFileError) as err:
        load_references({"images": [], "annotations": []})
    check(err, "<references>", "images", '"images" is empty', 'list the images')


def test_instance_annotations_are_not_captions() -> None:
    data = {"images": [{"id": 1}], "annotations": [{"image_id": 1, "bbox": [0, 0, 1, 1]}]}
    with pytest.raises(CaptionFileError) as err:
        load_references(data)
    check(err, "<references>", "annotations", "instance annotations", "captions_*.json")


def test_results_top_level_not_a_list() -> None:
    with pytest.raises(CaptionFileError) as err:
        load_results({"1": "a cat", "2": "a dog"})
    check(err, "<results>", "(top level)", "results must be a list", '"image_id": int(k)')
    with pytest.raises(CaptionFileError) as err:
        load_results(b"42")
    check(err, "<results>", "(top level)", "the number 42", "write a list of objects")


def test_no_results_at_all(tmp_path: Path) -> None:
    path = write(tmp_path, "res.json", [])
    with pytest.raises(CaptionFileError) as err:
        load_results(path)
    check(err, path, "(top level)", "no results at all", "add one")
    with pytest.raises(CaptionFileError) as err:
        match(load_references(REFS), {}, results_source="res.json")
    check(err, "res.json", "(top level)", "no results at all", "add one")


# ------------------------------------------------------------------------------------------
# Per-item problems: results


def test_result_not_an_object(tmp_path: Path) -> None:
    path = write(tmp_path, "res.json", [RESULTS[0], "a dog"])
    with pytest.raises(CaptionFileError) as err:
        load_results(path)
    check(err, path, "results[1]", 'is the string "a dog", not an object',
          '{"image_id": 42, "caption": "..."}')


def test_result_missing_image_id(tmp_path: Path) -> None:
    path = write(tmp_path, "res.json", [{"caption": "x"}, {"id": 5, "caption": "y"}])
    with pytest.raises(CaptionFileError) as err:
        load_results(path)
    check(err, path, "results[0]", '"image_id" is missing', '"image_id": 42')
    check(err, path, "results[1]", '"image_id" is missing', 'rename "id" to "image_id"')


@pytest.mark.parametrize(("value", "message", "fix"), [
    (True, "the boolean true, not an integer", "give the integer image id"),
    ("42", 'the string "42", not an integer', 'without quotes: "image_id": 42'),
    ("cat", 'the string "cat", not an integer', "give the integer image id"),
    (42.0, "the number 42.0, not an integer", 'without a decimal point or exponent: "image_id"'),
    (None, "null, not an integer", "give the integer image id"),
    ([42], "a list of 1 item, not an integer", "give the integer image id"),
])
def test_result_image_id_not_an_integer(tmp_path: Path, value: object, message: str,
                                        fix: str) -> None:
    path = write(tmp_path, "res.json", [{"image_id": value, "caption": "x"}])
    with pytest.raises(CaptionFileError) as err:
        load_results(path)
    check(err, path, "results[0]", message, fix)


def test_result_caption_missing_or_not_a_string(tmp_path: Path) -> None:
    path = write(tmp_path, "res.json", [
        {"image_id": 1},
        {"image_id": 2, "text": "a dog"},
        {"image_id": 3, "caption": None},
        {"image_id": 4, "caption": ["a cat", "the cat"]},
        {"image_id": 5, "caption": 7},
    ])
    with pytest.raises(CaptionFileError) as err:
        load_results(path)
    assert len(err.value.problems) == 5
    check(err, path, "results[0] (image_id 1)", '"caption" is missing', '"caption": "')
    check(err, path, "results[1] (image_id 2)", '"caption" is missing', 'rename "text"')
    check(err, path, "results[2] (image_id 3)", '"caption" is null, not a string', '"caption": "')
    check(err, path, "results[3] (image_id 4)", "a list of 2 strings", "exactly one string")
    check(err, path, "results[4] (image_id 5)", "the number 7, not a string", '"caption": "')


def test_two_results_for_one_image(tmp_path: Path) -> None:
    path = write(tmp_path, "res.json", [
        {"image_id": 1, "caption": "a"}, {"image_id": 2, "caption": "b"},
        {"image_id": 1, "caption": "c"},
    ])
    with pytest.raises(CaptionFileError) as err:
        load_results(path)
    problem = check(err, path, "results[2] (image_id 1)", "a second result for image 1",
                    "one result per image")
    assert "results[0]" in problem.message  # names both indices


def test_results_for_images_not_in_references() -> None:
    refs = load_references(REFS)
    results = {1: "a", 2: "b", 3: "c", 77: "x", 78: "y"}
    with pytest.raises(CaptionFileError) as err:
        match(refs, results, references_source="refs.json", results_source="res.json")
    problem = check(err, "res.json", "results", "2 results are for images not in refs.json",
                    "remove them")
    assert "77, 78" in problem.message
    # allow_missing does not excuse results for unknown images
    with pytest.raises(CaptionFileError):
        match(refs, results, allow_missing=True)


def test_no_result_is_for_a_reference_image() -> None:
    with pytest.raises(CaptionFileError) as err:
        match(load_references(REFS), {100 + i: "x" for i in range(30)},
              references_source="refs.json", results_source="res.json", allow_missing=True)
    problem = check(err, "res.json", "results", "none of the 30 results",
                    "annotation file of the split")
    assert "100, 101" in problem.message and "(20 more)" in problem.message


def test_references_without_results() -> None:
    refs = load_references(REFS)
    with pytest.raises(CaptionFileError) as err:
        match(refs, {1: "a cat"}, references_source="refs.json", results_source="res.json")
    problem = check(err, "res.json", "results", "2 of the 3 images in refs.json have no result",
                    "or pass allow_missing=True to score only the images that have results")
    assert "3, 2" in problem.message
    assert "--allow-missing" not in str(err.value)  # the command's spelling is the CLI's
    assert ("or give --allow-missing to score only the images that have results."
            in err.value.cli_text())
    assert "allow_missing=True" not in err.value.cli_text()
    assert match(refs, {2: "b", 1: "a"}, allow_missing=True) == [1, 2]


# ------------------------------------------------------------------------------------------
# Per-item problems: references


def test_reference_annotation_problems(tmp_path: Path) -> None:
    path = write(tmp_path, "refs.json", {
        "images": [{"id": 1}, {"id": 2}],
        "annotations": [
            {"image_id": 1, "id": 1, "caption": "ok"},
            "a caption",
            {"id": 3, "caption": "x"},
            {"image_id": "2", "id": 4, "caption": "x"},
            {"image_id": 2, "id": 5},
            {"image_id": 2, "id": 6, "caption": {"en": "x"}},
            {"image_id": 2, "id": 7, "caption": "fine"},
        ],
    })
    with pytest.raises(CaptionFileError) as err:
        load_references(path)
    assert len(err.value.problems) == 5
    check(err, path, "annotations[1]", "not an object", '{"image_id": 42')
    check(err, path, "annotations[2]", '"image_id" is missing', '"image_id": 42')
    check(err, path, "annotations[3]", 'the string "2", not an integer', 'without quotes')
    check(err, path, "annotations[4] (image_id 2)", '"caption" is missing', '"caption": "')
    check(err, path, "annotations[5] (image_id 2)", "not a string", '"caption": "')


def test_reference_for_image_not_in_images(tmp_path: Path) -> None:
    path = write(tmp_path, "refs.json", {
        "images": [{"id": 1}],
        "annotations": [{"image_id": 1, "caption": "a"}, {"image_id": 9, "caption": "b"}],
    })
    with pytest.raises(CaptionFileError) as err:
        load_references(path)
    check(err, path, "annotations[1] (image_id 9)", 'image_id 9 is not in "images"',
          'add {"id": 9} to "images"')


def test_image_with_no_references(tmp_path: Path) -> None:
    path = write(tmp_path, "refs.json", {
        "images": [{"id": 1}, {"id": 2}],
        "annotations": [{"image_id": 1, "caption": "a"}],
    })
    with pytest.raises(CaptionFileError) as err:
        load_references(path)
    check(err, path, "images[1] (id 2)", "image 2 has no reference captions",
          'remove it from "images"')


def test_duplicate_image_ids(tmp_path: Path) -> None:
    path = write(tmp_path, "refs.json", {
        "images": [{"id": 1}, {"id": 2}, {"id": 1}],
        "annotations": [{"image_id": 1, "caption": "a"}, {"image_id": 2, "caption": "b"}],
    })
    with pytest.raises(CaptionFileError) as err:
        load_references(path)
    problem = check(err, path, "images[2] (id 1)", "duplicate image id 1", "list each image once")
    assert "images[0]" in problem.message


def test_bad_image_entries(tmp_path: Path) -> None:
    path = write(tmp_path, "refs.json", {
        "images": [{"id": 1}, 2, {"file_name": "x.jpg"}, {"id": "3"}],
        "annotations": [{"image_id": 1, "caption": "a"}],
    })
    with pytest.raises(CaptionFileError) as err:
        load_references(path)
    assert len(err.value.problems) == 3
    check(err, path, "images[1]", "the number 2, not an object", '{"id": 42}')
    check(err, path, "images[2]", '"id" is missing', '{"id": 42}')
    check(err, path, "images[3]", 'the string "3", not an integer', '"id": 3')


# ------------------------------------------------------------------------------------------
# Reporting


def test_all_problems_are_reported_at_once(tmp_path: Path) -> None:
    path = write(tmp_path, "res.json", [
        {"image_id": 1, "caption": "a"},
        {"image_id": "2", "caption": "b"},   # 1: id is a string
        {"image_id": 3},                     # 2: no caption
        {"image_id": 1, "caption": "c"},     # 3: second result for image 1
        {"image_id": 4, "caption": "d"},
    ])
    with pytest.raises(CaptionFileError) as err:
        load_results(path)
    assert [p.item for p in err.value.problems] == [
        "results[1]", "results[2] (image_id 3)", "results[3] (image_id 1)"]
    text = str(err.value)
    assert text.startswith(f"3 problems in {path}:")
    assert text.count(f"{path}: results[") == 3
    assert text.count("Fix: ") == 3


def test_many_problems_are_truncated_in_str() -> None:
    with pytest.raises(CaptionFileError) as err:
        load_results([{"image_id": i} for i in range(25)])
    assert len(err.value.problems) == 25
    text = str(err.value)
    assert text.count("Fix: ") == 20
    assert text.endswith("... and 5 more")


def test_error_pickles() -> None:
    with pytest.raises(CaptionFileError) as err:
        load_results([{"image_id": 1}])
    again = pickle.loads(pickle.dumps(err.value))
    assert again.source == err.value.source and again.problems == err.value.problems
    assert str(again) == str(err.value)


# ------------------------------------------------------------------------------------------
# The real val2014 files


@needs_data
def test_real_val2014_round_trip() -> None:
    refs = load_references(VAL2014)
    assert len(refs) == 40_504
    assert sum(len(c) for c in refs.values()) == 202_654
    raw = json.loads(VAL2014.read_bytes())
    assert list(refs) == [img["id"] for img in raw["images"]]
    first = raw["images"][0]["id"]
    assert refs[first] == [a["caption"] for a in raw["annotations"] if a["image_id"] == first]
    assert load_references(VAL2014.read_bytes()) == refs
    assert load_references(raw) == refs


@needs_data
def test_real_fakecap1000_matches_in_reference_order() -> None:
    refs = load_references(VAL2014)
    results = load_results(DATA / "results_val2014_fakecap1000.json")
    assert len(results) == 1000
    with pytest.raises(CaptionFileError) as err:
        match(refs, results, references_source=str(VAL2014))
    assert "39504 of the 40504 images" in str(err.value)
    assert "allow_missing=True" in str(err.value)
    assert "--allow-missing" in err.value.cli_text()
    ids = match(refs, results, allow_missing=True)
    assert len(ids) == 1000 and set(ids) == set(results)
    order = {iid: i for i, iid in enumerate(refs)}
    assert ids == sorted(ids, key=order.__getitem__)


@needs_data
def test_real_full_results_match_every_image() -> None:
    refs4 = load_references(DATA / "captions_val2014_refs4.json")
    refs = load_references(VAL2014)
    assert list(refs4) == list(refs)
    # the 5th caption of each image is held out (a few images have 6 or 7 captions)
    assert all(len(refs4[i]) == len(refs[i]) - 1 >= 4 for i in refs)
    for name in ("results_val2014_heldout_human.json", "results_val2014_mismatched.json"):
        results = load_results(DATA / name)
        assert match(refs4, results) == list(refs4)


# --- image ids given in Python (bool is a subclass of int) -----------------------------


def test_bool_image_ids_are_refused_in_references_too() -> None:
    data = {"images": [{"id": True}, {"id": 2}],
            "annotations": [{"image_id": True, "id": 1, "caption": "a dog"},
                            {"image_id": 2, "id": 2, "caption": "a cat"}]}
    with pytest.raises(CaptionFileError) as err:
        load_references(data)
    text = str(err.value)
    assert 'images[0]: "id" is the boolean true, not an integer' in text
    assert 'annotations[0]: "image_id" is the boolean true, not an integer' in text


@pytest.mark.parametrize(("value", "message"), [
    (True, "image id True is a bool, not an integer (True == 1 in Python"),
    (False, "image id False is a bool"),
    ("42", "image id '42' is a str, not an integer"),
    (42.0, "image id 42.0 is a float, not an integer"),
    (None, "image id None is None, not an integer"),
])
def test_check_image_id_names_where_the_bad_id_is(value: object, message: str) -> None:
    with pytest.raises(TypeError, match=re.escape(f"image_ids[3]: {message}")) as err:
        check_image_id(value, "image_ids[3]")
    assert "\n" not in str(err.value)


def test_check_image_id_takes_numpy_integers_but_not_numpy_bools() -> None:
    numpy = pytest.importorskip("numpy")
    assert check_image_id(numpy.int64(391895), "x") == 391895
    assert type(check_image_id(numpy.int64(7), "x")) is int
    with pytest.raises(TypeError, match=r"is a bool_?, not an integer"):
        check_image_id(numpy.bool_(True), "x")
