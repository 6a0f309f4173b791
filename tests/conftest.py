"""Shared fixtures: the example FMUs, built once per test session with pythonfmu."""

from __future__ import annotations

from pathlib import Path

import pytest

from fmus.build import build_examples


@pytest.fixture(scope="session")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """name -> path of each example FMU (gain, integrator, fail, terminator)."""
    dest = tmp_path_factory.mktemp("fmus")
    return {p.stem.removeprefix("atvsim_"): p for p in build_examples(dest)}
