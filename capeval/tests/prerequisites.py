"""What a test needs that a machine may lack (Java, data, PostgreSQL, Chromium)."""

from __future__ import annotations

import os

import pytest


def missing(reason: str):
    """Skip locally; fail loudly under CI, where every differential test must run."""
    if os.environ.get("CI"):
        pytest.fail(f"{reason} (CI is set, so this is an error, not a skip)", pytrace=False)
    pytest.skip(reason)
