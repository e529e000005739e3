"""Writing a file whole or not at all: runs and pose pretraining last hours, and a crash,
a full disk or a second writer must never leave half a checkpoint or results file."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def replacing(path: Path | str) -> Iterator[Path]:
    """A temporary path beside `path` to write to; when the block ends without error it
    replaces `path` in one rename, otherwise it is removed and `path` is left as it was.
    The temporary name keeps `path`'s suffix (numpy's savez appends .npz to names
    without it) and holds the process id (two writers never share one)."""
    path = Path(path)
    partial = path.with_name(f"{path.stem}.{os.getpid()}.partial{path.suffix}")
    try:
        yield partial
        partial.replace(path)
    finally:
        partial.unlink(missing_ok=True)
