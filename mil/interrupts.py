"""One way to stop on Ctrl-C: the `mil` command prints one line and exits 130, never a traceback.

`cli.main` catches every `KeyboardInterrupt`; a command that can say what survived (a campaign's
stored runs) wraps its work in `hint(...)`, which turns the interrupt into an `Interrupted`
carrying that sentence. Worker processes ignore SIGINT (`ignore_in_worker` as a pool
initializer): the terminal sends it to the whole process group, and only the parent should
react, so that no worker prints a traceback of its own.
"""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterator
from contextlib import contextmanager


class Interrupted(KeyboardInterrupt):
    """Ctrl-C, with a sentence about what was kept (printed after `mil: interrupted: `)."""


@contextmanager
def hint(say: Callable[[], str]) -> Iterator[None]:
    """Inside this block an interrupt becomes `Interrupted(say())`."""
    try:
        yield
    except Interrupted:
        raise
    except KeyboardInterrupt:
        raise Interrupted(say()) from None


def ignore_in_worker() -> None:
    """Pool initializer: this worker leaves Ctrl-C to its parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def message(exc: KeyboardInterrupt) -> str:
    """The one line `mil` prints for an interrupt."""
    text = str(exc) if isinstance(exc, Interrupted) else ""
    return f"mil: interrupted: {text}" if text else "mil: interrupted"
