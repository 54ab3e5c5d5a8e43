"""The emergency collision-avoidance controller under test. Pure Python; no I/O, no plant."""
