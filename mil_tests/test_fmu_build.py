"""FMU build on demand: content hash, cache location, clear errors."""

from __future__ import annotations

import shutil

import pytest

from models import fmu_build
from models.fmu_build import SOURCE_DIR, FmuBuildError, ensure_build, source_hash


@pytest.mark.req("FMU-012")
def test_hash_follows_the_sources_content(tmp_path):
    copy = tmp_path / "fmu_src"
    shutil.copytree(SOURCE_DIR, copy)
    assert source_hash(copy) == source_hash(SOURCE_DIR)
    model = copy / "src" / "vm_model.c"
    model.write_text(model.read_text() + "\n/* changed */\n")
    assert source_hash(copy) != source_hash(SOURCE_DIR)


@pytest.mark.req("FMU-012")
def test_cached_build_is_reused_and_lives_outside_git(fmu_path):
    build = ensure_build()
    assert build.fmu == fmu_path and build.fmu.is_file() and build.bench.is_file()
    assert build.hash == source_hash() and build.hash in str(build.fmu)
    assert SOURCE_DIR.parent not in build.fmu.parents
    mtime = build.fmu.stat().st_mtime_ns
    assert ensure_build().fmu.stat().st_mtime_ns == mtime  # no rebuild


@pytest.mark.req("FMU-012")
def test_broken_source_reports_the_compiler_output(tmp_path, monkeypatch):
    if shutil.which("cmake") is None:
        pytest.skip("cmake is not installed")
    copy = tmp_path / "fmu_src"
    shutil.copytree(SOURCE_DIR, copy)
    model = copy / "src" / "vm_tire.c"
    model.write_text(model.read_text() + "\nint broken(void) { return undefined_name; }\n")
    monkeypatch.setenv("MIL_CACHE_DIR", str(tmp_path / "cache"))
    with pytest.raises(FmuBuildError, match="undefined_name"):
        fmu_build.ensure_build(copy)
    assert (tmp_path / "cache" / "fmu").is_dir()
