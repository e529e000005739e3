"""Shared fixtures: the COCO val2014 data and the official tool as an oracle.

Both skip where their prerequisite is missing (no data, no Java, no pycocoevalcap), so a
plain ``pytest`` passes on a machine without them; under CI (env ``CI`` set) a missing
prerequisite fails instead, so the differential tests can never silently stop running.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from prerequisites import missing

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_COCO_DATA = REPO_ROOT.parent / "shared" / "data" / "coco-val2014"
DEFAULT_OFFICIAL_OUTPUTS = REPO_ROOT.parent / "shared" / "reference" / "official-outputs"


# METEOR's compiled resources: kept between local runs, away from the user's cache.
os.environ.setdefault("CAPEVAL_CACHE_DIR", str(REPO_ROOT / ".pytest_cache" / "capeval-cache"))


@pytest.fixture(scope="session")
def coco_data_dir() -> Path:
    """Folder of the COCO val2014 caption files (``CAPEVAL_COCO_DATA`` or shared/data)."""
    path = Path(os.environ.get("CAPEVAL_COCO_DATA", DEFAULT_COCO_DATA))
    if not (path / "captions_val2014.json").is_file():
        missing(f"COCO val2014 data not found at {path} (set CAPEVAL_COCO_DATA)")
    return path


@pytest.fixture(scope="session")
def official_outputs_dir() -> Path:
    """Folder of recorded official outputs (``CAPEVAL_OFFICIAL_OUTPUTS`` or shared/reference)."""
    path = Path(os.environ.get("CAPEVAL_OFFICIAL_OUTPUTS", DEFAULT_OFFICIAL_OUTPUTS))
    if not (path / "ptb_edge_cases.jsonl").is_file():
        missing(f"recorded official outputs not found at {path}")
    return path


@pytest.fixture(scope="session")
def java_available() -> bool:
    """True when Java and pycocoevalcap are both there; skips (or fails under CI) if not."""
    if shutil.which("java") is None:
        missing("java is not on PATH: the official tokenizer cannot run")
    if importlib.util.find_spec("pycocoevalcap") is None:
        missing("pycocoevalcap is not installed: the official tokenizer is missing")
    return True


@pytest.fixture(scope="session")
def meteor():
    """`capeval.Meteor` over the installed pycocoevalcap's resources (skips, or fails
    under CI, without them)."""
    import capeval

    try:
        return capeval.Meteor()
    except capeval.MeteorResourcesError as error:
        missing(str(error))


@pytest.fixture(scope="session")
def official(java_available) -> Callable[[list[str]], list[str]]:
    """The official wrapper's tokenization, ``list[str] -> list[str]``, one JVM per call.

    Strictly aligned (see ``oracle.official_tokenize``); call it once per module
    on a whole batch, not once per caption.
    """
    from oracle import official_tokenize

    return official_tokenize
