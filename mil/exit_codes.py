"""The `mil` command's exit codes, one meaning each, so that a CI pipeline can gate on them.

0 every criterion met (or nothing to judge), 1 a criterion not met (a campaign run failed or
errored, a protocol requirement or a traced requirement not met, FMU validation problems),
2 bad input (a `UserError`), 130 interrupted (Ctrl-C). `--no-fail` turns 1 into 0 for
exploration; bad input and interrupts keep their codes.
"""

from __future__ import annotations

import argparse

OK = 0
NOT_MET = 1
BAD_INPUT = 2
INTERRUPTED = 130


def add_no_fail(parser: argparse.ArgumentParser) -> None:
    """The `--no-fail` flag of a command that judges criteria."""
    parser.add_argument(
        "--no-fail",
        action="store_true",
        help="exit 0 even when a criterion is not met (exploration); bad input still exits 2",
    )


def verdict(met: bool, args: argparse.Namespace) -> int:
    """The exit code of a command whose criteria were `met` (or not), honouring --no-fail."""
    return OK if met or getattr(args, "no_fail", False) else NOT_MET
