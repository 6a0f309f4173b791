"""Files the master, the campaign store and the plots write get the user's umask's mode
(``open()``'s), not ``tempfile.mkstemp``'s 0o600, although each is written atomically
(a temporary file moved into place)."""

from __future__ import annotations

import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

WRITE_ALL = textwrap.dedent(
    """
    import os, sys
    os.umask(int(sys.argv[2], 8))
    from pathlib import Path
    import numpy as np
    from cosim.observers import atomic_write
    from atvsim.campaign.store import write_parquet_atomic
    from atvsim.plotting import plot_overlay

    out = Path(sys.argv[1])
    with atomic_write(out / "summary.json") as f:
        f.write("{}")
    write_parquet_atomic(out / "run.parquet", {"time": np.arange(3.0)}, {})
    data = {"time": np.arange(3.0), "x": np.arange(3.0)}
    plot_overlay(data, [("x", "b-", "x")], out / "plot.png", title="t", ylabel="x")
    """
)


@pytest.mark.heavy
@pytest.mark.parametrize("umask, expected", [("022", 0o644), ("027", 0o640), ("077", 0o600)])
def test_results_take_the_users_umask(tmp_path, umask, expected):
    done = subprocess.run(
        [sys.executable, "-c", WRITE_ALL, str(tmp_path), umask], cwd=ROOT, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["plot.png", "run.parquet", "summary.json"], files  # no temporary file left
    for p in tmp_path.iterdir():
        assert stat.S_IMODE(p.stat().st_mode) == expected, (p.name, oct(p.stat().st_mode))
