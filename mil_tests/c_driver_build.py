"""Builds the C test driver (fmu_src/tests/fmi_driver.c) next to its own build of the FMU library.

Two variants of one CMake configuration (-DVM_TESTS=ON): "sanitize" instruments the library and
the driver with AddressSanitizer and UndefinedBehaviorSanitizer (FMU-020), "plain" is the
optimized build with debug info that valgrind runs (FMU-021). Each is built once per source hash
into <cache>/fmu-tests/<hash>-<variant>/ under a file lock, so pytest-xdist workers wait for the
first build instead of racing; the FMU build itself (models.fmu_build) is not touched.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

from models.fmu_build import MODEL_IDENTIFIER, SOURCE_DIR, build_once, cache_root, cmake_build
from models.fmu_build import source_hash as fmu_source_hash

VARIANTS = {"sanitize": "-DVM_SANITIZE=ON", "plain": "-DVM_SANITIZE=OFF"}
DRIVER = "fmi_driver"


@dataclass(frozen=True)
class DriverBuild:
    """The driver program and the library it was built with (same sources, same GUID)."""

    variant: str
    driver: Path
    library: Path


def ensure_driver(variant: str, source_dir: Path = SOURCE_DIR) -> DriverBuild:
    """Returns the driver build of the current sources in this variant, building it if needed."""
    if variant not in VARIANTS:
        raise ValueError(f"variant {variant!r} is not one of {sorted(VARIANTS)}")
    key = f"{fmu_source_hash(source_dir)}-{variant}"
    target = cache_root() / "fmu-tests" / key
    build = DriverBuild(
        variant=variant, driver=target / DRIVER, library=target / f"{MODEL_IDENTIFIER}.so"
    )
    build_once(target, lambda work: _build(source_dir, work, build))
    return build


def _build(source_dir: Path, work: Path, build: DriverBuild) -> None:
    cmake_build(
        source_dir,
        work,
        what="the C test driver",
        build_type="RelWithDebInfo",
        options=("-DVM_TESTS=ON", VARIANTS[build.variant]),
        targets=(DRIVER, MODEL_IDENTIFIER),
    )
    shutil.copy2(work / DRIVER, build.driver)
    shutil.copy2(work / f"{MODEL_IDENTIFIER}.so", build.library)
