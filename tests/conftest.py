"""Shared fixtures: the example FMUs, built once per test session with pythonfmu."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

# Scenarios build atvsim's FMUs on demand into a cache (fmus/catalog.py): keep the test
# session's builds apart from the user's cache.
os.environ.setdefault("ATVSIM_FMU_CACHE", tempfile.mkdtemp(prefix="atvsim-test-fmus-"))

from fmus.build import build_examples


@pytest.fixture(scope="session")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """name -> path of each example FMU (gain, integrator, fail, terminator)."""
    dest = tmp_path_factory.mktemp("fmus")
    return {p.stem.removeprefix("atvsim_"): p for p in build_examples(dest)}
