"""Builds the plant FMUs (FMI 2.0 and FMI 3.0 from one model) on demand into a content-addressed
cache, safely across processes.

The cache key is a hash of every file under `fmu_src/`, of this build recipe (what it copies into
the cache) and the fmpy version (whose FMI headers the build uses), so an edited source gives a
new build and an unchanged tree reuses the old one.
Builds run under a file lock: parallel pytest-xdist or campaign workers wait for the first one
instead of racing. Default cache: ~/.cache/mil-bench/fmu/<hash>/ (MIL_CACHE_DIR replaces
~/.cache/mil-bench).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import fmpy
from filelock import FileLock

from common.errors import UserError

SOURCE_DIR = Path(__file__).resolve().parent.parent / "fmu_src"
MODEL_IDENTIFIER = "VehiclePlant"
_DONE = "build-complete"


class FmuBuildError(UserError):
    """The FMU could not be built (cmake or the compiler failed, or a tool is missing)."""


@dataclass(frozen=True)
class FmuBuild:
    """The products of one build: the FMI 2.0 FMU and its extracted folder, the FMI 3.0 FMU of
    the same model and variable table and its extracted folder, the C benchmark program and the
    host's one-call step library (`fmu_src/host/`, used by `models.plant`)."""

    hash: str
    fmu: Path
    unzipped: Path
    bench: Path
    fmu3: Path
    unzipped3: Path
    host_step: Path

    def fmu_of(self, fmi: int) -> Path:
        """The FMU of FMI version `fmi` (2 or 3)."""
        if fmi not in (2, 3):
            raise UserError(f"--fmi {fmi}: the plant FMU exists for FMI 2 and 3 only")
        return self.fmu if fmi == 2 else self.fmu3


def fmi_headers_dir() -> Path:
    """fmpy's folder of FMI headers, which the build compiles against."""
    return Path(fmpy.__file__).resolve().parent / "c-code"


def source_hash(source_dir: Path = SOURCE_DIR) -> str:
    """Content hash of the FMU sources (paths and bytes), of this build recipe (what it copies
    into the cache) and the fmpy version."""
    if not (source_dir / "CMakeLists.txt").is_file():
        raise FmuBuildError(f"{source_dir}: no CMakeLists.txt; the FMU sources are missing")
    digest = hashlib.sha256(f"fmpy {fmpy.__version__}\n".encode())
    digest.update(Path(__file__).read_bytes() + b"\0")
    for path in sorted(p for p in source_dir.rglob("*") if p.is_file()):
        rel = path.relative_to(source_dir).as_posix()
        if "__pycache__" in rel:
            continue
        digest.update(rel.encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def cache_root() -> Path:
    """Root of the bench's cache: $MIL_CACHE_DIR or ~/.cache/mil-bench."""
    env = os.environ.get("MIL_CACHE_DIR")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "mil-bench"


def ensure_build(source_dir: Path = SOURCE_DIR) -> FmuBuild:
    """Returns the build of the current sources, building it first if needed."""
    key = source_hash(source_dir)
    target = cache_root() / "fmu" / key
    build = FmuBuild(
        hash=key,
        fmu=target / f"{MODEL_IDENTIFIER}.fmu",
        unzipped=target / MODEL_IDENTIFIER,
        bench=target / "vm_bench",
        fmu3=target / f"{MODEL_IDENTIFIER}-fmi3.fmu",
        unzipped3=target / f"{MODEL_IDENTIFIER}-fmi3",
        host_step=target / "vm_host_step.so",
    )
    build_once(target, lambda work: _build(source_dir, work, build))
    return build


def build_once(target: Path, make: Callable[[Path], None]) -> None:
    """Runs `make(work)` for a fresh `target` folder unless a finished build is already there.

    A file lock next to `target` makes parallel processes (pytest-xdist, campaign workers) wait
    for the first build instead of racing; `make` builds in `target/build` and copies what it
    keeps into `target`; the build folder is removed and a marker file says the build finished.
    """
    if (target / _DONE).is_file():
        return
    target.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(str(target.parent / f"{target.name}.lock")):
        if (target / _DONE).is_file():
            return
        if target.exists():
            shutil.rmtree(target)
        work = target / "build"
        work.mkdir(parents=True)
        make(work)
        shutil.rmtree(work)
        (target / _DONE).write_text(target.name + "\n")


def ensure_fmu(fmi: int = 2) -> Path:
    """Path to the plant FMU (FMI version `fmi`) of the current sources (built on demand)."""
    return ensure_build().fmu_of(fmi)


def _run(command: list[str], what: str) -> None:
    try:
        result = subprocess.run(command, capture_output=True, text=True, check=False)
    except FileNotFoundError as exc:
        raise FmuBuildError(f"cannot run {command[0]!r}: {exc}; install CMake >= 3.16") from exc
    if result.returncode != 0:
        raise FmuBuildError(
            f"building {what} failed: {' '.join(command)} exited with {result.returncode}\n"
            f"{result.stdout}\n{result.stderr}"
        )


def cmake_build(
    source_dir: Path,
    work: Path,
    *,
    what: str,
    build_type: str = "Release",
    options: tuple[str, ...] = (),
    targets: tuple[str, ...] = (),
) -> None:
    """Configures and builds the FMU sources into `work` against fmpy's FMI headers (Ninja when
    it is installed); `options` are extra -D settings, `targets` the targets to build (all if
    empty). Failures raise FmuBuildError with the tool's output, naming `what` was built."""
    if shutil.which("cmake") is None:
        raise FmuBuildError("cmake was not found on PATH; install CMake >= 3.16 and a C compiler")
    configure = [
        "cmake",
        "-S",
        str(source_dir),
        "-B",
        str(work),
        f"-DCMAKE_BUILD_TYPE={build_type}",
        f"-DFMI_HEADERS_DIR={fmi_headers_dir()}",
        f"-DPython3_EXECUTABLE={sys.executable}",
        *options,
    ]
    if shutil.which("ninja"):
        configure += ["-G", "Ninja"]
    _run(configure, what)
    _run(["cmake", "--build", str(work), *(["--target", *targets] if targets else [])], what)


def _build(source_dir: Path, work: Path, build: FmuBuild) -> None:
    cmake_build(source_dir, work, what="the FMU")
    shutil.copy2(work / f"{MODEL_IDENTIFIER}.fmu", build.fmu)
    shutil.copy2(work / f"{MODEL_IDENTIFIER}-fmi3.fmu", build.fmu3)
    shutil.copy2(work / "vm_bench", build.bench)
    shutil.copy2(work / "vm_host_step.so", build.host_step)
    for fmu, folder in ((build.fmu, build.unzipped), (build.fmu3, build.unzipped3)):
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(folder)
