"""Files written whole or not at all (checkpoints, results, cached demonstrations)."""

from __future__ import annotations

import numpy as np
import pytest

from visuomotor.files import replacing


def test_replacing_writes_whole_files_or_leaves_the_old_one(tmp_path):
    target = tmp_path / "results.json"
    target.write_text("old")
    with pytest.raises(RuntimeError), replacing(target) as partial:
        partial.write_text("half")
        raise RuntimeError("disk full")
    assert target.read_text() == "old" and list(tmp_path.iterdir()) == [target]
    with replacing(target) as partial:
        assert partial.suffix == ".json" and partial.parent == tmp_path
        partial.write_text("new")
        assert target.read_text() == "old"  # until the block ends
    assert target.read_text() == "new" and list(tmp_path.iterdir()) == [target]
    with replacing(tmp_path / "model.npz") as partial:  # savez keeps a name ending .npz
        np.savez(partial, a=np.arange(3))
    np.testing.assert_array_equal(np.load(tmp_path / "model.npz")["a"], np.arange(3))
