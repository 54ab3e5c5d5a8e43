"""Issue 18 (task C): `timeseries.csv` is written by the csv module's own float formatting; its
text equals the per-value `repr(float(v))` it replaces, byte for byte."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from mil.loop import Channel
from mil.results import read_csv, write_csv


def _per_value_text(channels: tuple[Channel, ...], data: dict[str, np.ndarray]) -> str:
    """The file as it was written before: `repr(float(v))` of every value, row by row."""
    out = io.StringIO(newline="")
    w = csv.writer(out, lineterminator="\n")
    names = [c.name for c in channels]
    w.writerow(names)
    for row in zip(*(data[n].tolist() for n in names), strict=True):
        w.writerow([repr(float(v)) for v in row])
    return out.getvalue()


@pytest.mark.req("PRQ-003")
def test_the_timeseries_csv_text_equals_the_per_value_repr(tmp_path) -> None:
    rng = np.random.default_rng(18)
    special = np.array([0.0, -0.0, np.nan, np.inf, -np.inf, 1e-310, 5e-324, 1.7976931348623157e308])
    data = {
        "t": np.arange(400) * 0.01,
        "wide": rng.standard_normal(400) * 10.0 ** rng.integers(-300, 300, 400),
        "special": np.resize(special, 400),
        "ints": np.arange(400, dtype=np.int64) - 200,
        "flags": np.arange(400) % 3 == 0,
        "single": rng.standard_normal(400).astype(np.float32),
    }
    channels = tuple(Channel(n, "1", n) for n in data)
    path = tmp_path / "timeseries.csv"
    write_csv(path, channels, data)
    assert path.read_text(encoding="utf-8") == _per_value_text(channels, data)
    back = read_csv(path)
    for name, values in data.items():  # and every double reads back to itself
        assert np.array_equal(back[name], np.asarray(values, dtype=np.float64), equal_nan=True)
