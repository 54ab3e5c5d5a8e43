"""The plant FMU for a `mil` command, saying so on stderr when it has to be built first (the
first use of a source tree takes about 15 s of CMake and compiler, which would look like a hang).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TextIO

from models import fmu_build


def announce_build(stream: TextIO | None = None) -> bool:
    """Print one line on `stream` (stderr) when the FMU of the current sources is not built yet;
    whether it was missing."""
    target = fmu_build.cache_root() / "fmu" / fmu_build.source_hash()
    if (target / fmu_build._DONE).is_file():
        return False
    print(
        f"mil: building the plant FMU into {target} (first use of these sources, about 15 s)...",
        file=stream or sys.stderr,
        flush=True,
    )
    return True


def ensure_fmu(stream: TextIO | None = None) -> Path:
    """The FMU of the current sources, announced on `stream` when it is built first."""
    announce_build(stream)
    return fmu_build.ensure_fmu()
