"""Unpacking uploads: one JSON, or a zip of COCO-named files; hostile zips refused."""

from __future__ import annotations

import io
import json
import zipfile

import pytest

from capeval.server.services.submissions import SubmissionRefused
from capeval.server.services.uploads import split_files

VAL = json.dumps([{"image_id": 1, "caption": "a dog"}]).encode()
TEST = json.dumps([{"image_id": 2, "caption": "a cat"}]).encode()


def _zip(members, compression=zipfile.ZIP_DEFLATED):
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression) as archive:
        for name, data in members:
            archive.writestr(name, data)
    return buffer.getvalue()


def test_a_json_file_and_a_zip_of_coco_named_files():
    assert split_files("captions_val2014_fakecap_results.json", VAL) == {
        "val2014": ("captions_val2014_fakecap_results.json", VAL)}
    assert split_files("mine.json", VAL) == {"": ("mine.json", VAL)}
    files = split_files("all.zip", _zip([("captions_val2014_m_results.json", VAL),
                                         ("captions_test2014_m_results.json", TEST)]))
    assert files == {"val2014": ("captions_val2014_m_results.json", VAL),
                     "test2014": ("captions_test2014_m_results.json", TEST)}


@pytest.mark.parametrize("members, expected", [
    ([("../captions_val2014_m_results.json", VAL)], "top level"),
    ([("/etc/captions_val2014_m_results.json", VAL)], "top level"),
    ([("dir/captions_val2014_m_results.json", VAL)], "top level"),
    ([("results.json", VAL)], "not named captions_<split>"),
    ([("captions_val2014_a_results.json", VAL), ("captions_val2014_b_results.json", VAL)],
     "a second file for val2014"),
    ([], "holds no results file"),
])
def test_bad_zips_are_refused_with_every_problem(members, expected):
    with pytest.raises(SubmissionRefused) as refused:
        split_files("up.zip", _zip(members))
    assert refused.value.status == 422 and expected in str(refused.value)


def test_zip_bombs_stop_at_the_limit_whatever_the_headers_say():
    bomb = _zip([("captions_val2014_m_results.json", b"\0" * 5_000_000)])
    assert len(bomb) < 20_000
    with pytest.raises(SubmissionRefused, match="more than the limit") as refused:
        split_files("bomb.zip", bomb, max_bytes=1_000_000)
    assert refused.value.status == 413
    # a member whose header understates its size is still cut off while reading
    raw = bytearray(bomb)
    for signature in (b"PK\x03\x04", b"PK\x01\x02"):  # local and central headers
        at = raw.find(signature)
        offset = 22 if signature == b"PK\x03\x04" else 24
        raw[at + offset: at + offset + 4] = (100).to_bytes(4, "little")
    with pytest.raises(SubmissionRefused) as refused:
        split_files("liar.zip", bytes(raw), max_bytes=1_000_000)
    assert refused.value.status in (413, 422)


def test_a_broken_zip_is_refused():
    with pytest.raises(SubmissionRefused, match="not a readable zip"):
        split_files("up.zip", b"PK\x03\x04 not really")
