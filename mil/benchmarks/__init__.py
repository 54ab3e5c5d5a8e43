"""Benchmark sections of `mil bench`, one module per section, each with `run() -> dict`."""
