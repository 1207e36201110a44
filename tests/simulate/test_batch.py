"""Batches of simulations (simulate/batch.py): order, determinism, bounded draw, errors."""

from pathlib import Path

import numpy as np
import pytest

from simulate.assembly import Crack
from simulate.batch import Case, simulate_batch
from simulate.crankshaft import load_crankshaft
from simulate.engine import load_engine
from simulate.fast import run_fast
from simulate.loads import OperatingPoint
from simulate.spectra import CHANNELS

DATA = Path(__file__).resolve().parents[2] / "data"


@pytest.fixture(scope="module")
def cases():
    crank = load_crankshaft(DATA / "crankshafts" / "paper_4cyl.toml")
    engine = load_engine(DATA / "engines" / "paper_engine.toml")
    return [Case(crank, engine, OperatingPoint(3000.0), None),
            Case(crank, engine, OperatingPoint(2500.0), Crack(16, 0.3)),
            Case(crank, engine, OperatingPoint(3000.0, harmonics=None), Crack(23, 0.1))]


def test_batch_in_order_equals_single_runs_and_pool_equals_serial(cases):
    serial = list(simulate_batch(cases, chunk_size=2))
    assert [r.index for r in serial] == [0, 1, 2]
    one = run_fast(cases[1].crankshaft, cases[1].engine, cases[1].point, cases[1].crack)
    assert np.array_equal(serial[1].half_orders, np.array([one.half_orders[c] for c in CHANNELS]))
    assert serial[0].switches == 0 and serial[1].switches > 0 and all(r.steady for r in serial)
    pooled = list(simulate_batch(iter(cases), workers=2, chunk_size=1, keep_signals=True))
    assert [r.index for r in pooled] == [0, 1, 2]
    for a, b in zip(serial, pooled):
        assert np.array_equal(a.half_orders, b.half_orders)  # bit-identical across processes
    assert pooled[2].signals.shape[0] == len(CHANNELS) and pooled[2].signal_step_s > 0


def test_batch_draws_cases_lazily(cases):
    drawn = []

    def source():
        for c in cases * 100:  # far more than is consumed
            drawn.append(c)
            yield c

    first = next(simulate_batch(source(), chunk_size=2))
    assert first.index == 0 and len(drawn) == 2


def test_batch_rejects_bad_arguments(cases):
    with pytest.raises(ValueError, match="solver"):
        next(simulate_batch(cases, solver="magic"))
    with pytest.raises(ValueError, match="workers"):
        next(simulate_batch(cases, workers=0))
