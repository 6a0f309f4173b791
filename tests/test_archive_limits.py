"""Bounded archives (cosim.fmu.ArchiveLimits): an FMU or SSP whose declared unpacked
size, compression ratio or member count passes its limit is refused before anything is
extracted, with the sizes and the setting to change; generated bombs, kept small by
setting the limits low."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from cosim import SystemFileError
from cosim.fmu import ArchiveLimits, check_fmu, extract_archive
from cosim.ssp import load_ssp

ROOT = Path(__file__).resolve().parents[1]


def _bomb(path: Path, members: int = 1, size: int = 8 << 20) -> Path:
    """A valid zip whose members are ``size`` zero bytes each (they compress ~1000:1)."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>")
        for k in range(members):
            z.writestr(f"resources/zeros{k}.bin", bytes(size))
    return path


def test_an_archive_past_the_unpacked_limit_is_refused_and_nothing_extracted(tmp_path):
    bomb = _bomb(tmp_path / "big.fmu", members=3, size=4 << 20)
    target = tmp_path / "out"
    why = extract_archive(bomb, target, ArchiveLimits(max_unpacked=10 << 20, max_ratio=1e9))
    assert "would unpack to 12.0 MiB, more than the limit of 10.0 MiB (ATVSIM_MAX_UNPACKED)" in why
    assert not target.exists()


def test_a_compression_ratio_past_the_limit_is_refused(tmp_path):
    bomb = _bomb(tmp_path / "ratio.fmu", size=16 << 20)
    why = extract_archive(bomb, tmp_path / "out", ArchiveLimits())
    assert "member 'resources/zeros0.bin' unpacks" in why and "into 16.0 MiB" in why and "zip bomb" in why
    # a legitimate, well compressing member under 1 MiB is not a bomb
    assert (
        extract_archive(_bomb(tmp_path / "small.fmu", size=512 << 10), tmp_path / "ok", ArchiveLimits())
        is None
    )


def test_too_many_members_are_refused(tmp_path):
    many = _bomb(tmp_path / "many.fmu", members=20, size=10)
    why = extract_archive(many, tmp_path / "out", ArchiveLimits(max_members=10))
    assert "has 21 members, more than the limit of 10 (ATVSIM_MAX_MEMBERS)" in why


def test_the_limits_come_from_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("ATVSIM_MAX_UNPACKED", "3M")
    monkeypatch.setenv("ATVSIM_MAX_RATIO", "5000")
    assert ArchiveLimits.from_environment() == ArchiveLimits(3 << 20, 5000.0, 100_000)
    package, problems = check_fmu(_bomb(tmp_path / "env.fmu", size=4 << 20))
    assert package is None and "more than the limit of 3.0 MiB" in problems[0].what
    monkeypatch.setenv("ATVSIM_MAX_UNPACKED", "lots")
    with pytest.raises(ValueError, match=r"\$ATVSIM_MAX_UNPACKED = 'lots' is not a positive number"):
        ArchiveLimits.from_environment()
    assert "ATVSIM_MAX_UNPACKED" in extract_archive(tmp_path / "env.fmu", tmp_path / "x")


def test_an_ssp_bomb_and_the_cli(tmp_path):
    ssp = _bomb(tmp_path / "bomb.ssp", size=16 << 20)
    with pytest.raises(SystemFileError, match="zip bomb"):
        load_ssp(ssp)
    fmu = _bomb(tmp_path / "bomb.fmu", size=16 << 20)
    done = subprocess.run(
        [sys.executable, "-m", "atvsim.cli", "validate", str(fmu)], capture_output=True, text=True, cwd=ROOT
    )
    assert done.returncode == 3 and "zip bomb" in done.stderr, done.stderr


def _with_description(fmu: Path, dest: Path, text: str) -> Path:
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(dest, "w") as out:
        for item in src.infolist():
            out.writestr(item, text if item.filename == "modelDescription.xml" else src.read(item))
    return dest


def test_external_entities_and_billion_laughs_are_refused(fmus, tmp_path):
    """XML attacks in a model description: an external entity (XXE) and nine levels of
    entity expansion (a billion laughs) are refused as malformed, nothing is read."""
    with zipfile.ZipFile(fmus["gain"]) as z:
        body = z.read("modelDescription.xml").decode().split("?>", 1)[1]
    xxe = '<?xml version="1.0"?><!DOCTYPE m [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
    xxe += body.replace('description="', 'description="&x;', 1)
    package, problems = check_fmu(_with_description(fmus["gain"], tmp_path / "xxe.fmu", xxe))
    assert package is None and "external entity" in problems[0].what
    levels = "".join(f'<!ENTITY l{k} "{f"&l{k - 1};" * 10 if k else "lol"}">' for k in range(10))
    laughs = f'<?xml version="1.0"?><!DOCTYPE m [{levels}]>' + body.replace(
        'description="', 'description="&l9;', 1
    )
    package, problems = check_fmu(_with_description(fmus["gain"], tmp_path / "lol.fmu", laughs))
    assert package is None and "not well-formed XML" in problems[0].what
