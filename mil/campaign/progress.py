"""Campaign progress on stderr: a tqdm bar on a terminal, plain periodic lines otherwise."""

from __future__ import annotations

import sys
import time
from typing import TextIO

from tqdm import tqdm


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}h{minutes:02d}m{secs:02d}s" if hours else f"{minutes}m{secs:02d}s"


class Progress:
    """Counts finished runs; `done`, `failed` and `errors` start from an earlier invocation's."""

    def __init__(
        self,
        label: str,
        total: int,
        done: int = 0,
        stream: TextIO | None = None,
        interval: float = 10.0,
        bar: bool | None = None,
        failed: int = 0,
        errors: int = 0,
    ):
        self.stream = stream or sys.stderr
        self.label, self.total, self.done = label, total, done
        self.failed, self.errors = failed, errors
        self.interval = interval
        self._start = self._last = time.monotonic()
        self._resumed = done
        use_bar = self.stream.isatty() if bar is None else bar
        self._bar = (
            tqdm(total=total, initial=done, desc=label, unit="run", file=self.stream, leave=True)
            if use_bar
            else None
        )
        if self._bar is None and done:
            self._line(f"resuming: {done} of {total} runs already done")

    def _line(self, text: str) -> None:
        print(f"{self.label}: {text}", file=self.stream, flush=True)

    def eta(self) -> float | None:
        """Seconds left at the rate of this invocation, None before the first run."""
        ran = self.done - self._resumed
        if ran <= 0:
            return None
        return (time.monotonic() - self._start) / ran * (self.total - self.done)

    def status(self) -> str:
        eta = self.eta()
        return (
            f"{self.done}/{self.total} runs, {self.failed} failed, {self.errors} errors, "
            f"ETA {'?' if eta is None else _duration(eta)}"
        )

    def update(self, verdict: str) -> None:
        self.done += 1
        self.failed += verdict == "fail"
        self.errors += verdict == "error"
        if self._bar is not None:
            self._bar.set_postfix(failed=self.failed, errors=self.errors, refresh=False)
            self._bar.update(1)
            return
        now = time.monotonic()
        if now - self._last >= self.interval or self.done == self.total:
            self._last = now
            self._line(self.status())

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        else:
            elapsed = _duration(time.monotonic() - self._start)
            self._line(f"finished: {self.status().split(', ETA')[0]} in {elapsed}")
