"""The plant FMU for a `mil` command, saying so on stderr when it has to be built first (the
first use of a source tree takes about 15 s of CMake and compiler, which would look like a hang).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TextIO

from models import fmu_build


def ensure_fmu(stream: TextIO | None = None) -> Path:
    """The FMU of the current sources; a line on `stream` (stderr) before a build starts."""
    key = fmu_build.source_hash()
    target = fmu_build.cache_root() / "fmu" / key
    if not (target / fmu_build._DONE).is_file():
        print(
            f"mil: building the plant FMU into {target} (first use of these sources, "
            "about 15 s)...",
            file=stream or sys.stderr,
            flush=True,
        )
    return fmu_build.ensure_fmu()
