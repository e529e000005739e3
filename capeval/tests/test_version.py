"""capeval has one version, written once in capeval/Cargo.toml: the Python package's
metadata (maturin), the compiled core and `capeval.__version__` all read it."""

from __future__ import annotations

import importlib.metadata
import tomllib
from pathlib import Path

import capeval
from capeval import _core

CAPEVAL = Path(__file__).resolve().parents[1]


def _toml(path: Path) -> dict:
    return tomllib.loads(path.read_text(encoding="utf-8"))


def test_every_version_is_cargos_workspace_version():
    cargo = _toml(CAPEVAL / "Cargo.toml")["workspace"]["package"]["version"]
    assert capeval.__version__ == _core.__version__ == cargo
    assert importlib.metadata.version("capeval") == cargo
    assert capeval.__version__ in capeval.evaluate({1: ["a cat"]}, {1: "a cat"},
                                                   ["bleu"]).signature


def test_the_version_is_written_nowhere_else():
    assert "version" not in _toml(CAPEVAL / "pyproject.toml")["project"]
    assert "version" in _toml(CAPEVAL / "pyproject.toml")["project"]["dynamic"]
    for crate in (CAPEVAL / "Cargo.toml", CAPEVAL / "crates/core/Cargo.toml"):
        assert _toml(crate)["package"]["version"] == {"workspace": True}, crate
