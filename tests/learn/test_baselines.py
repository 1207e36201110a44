"""The baselines' cache (learn/baselines.py): an evaluation that reads the fitted baselines from it
writes the same files as one that fits them, and the key moves with anything the fit depends on."""

import json
import pickle

import numpy as np
import pytest

from learn import baselines
from learn.baselines import Baselines, baseline_key, cached_baselines, default_cache
from learn.evaluate import evaluate
from simulate import numerics
from simulate.cli import main


def _evaluated(run_dir, data, out, cache, capsys):
    evaluate(run_dir / "model.pt", data, out, resamples=10, progress=True, figures=False, baseline_cache=cache)
    return (out / "metrics.json").read_bytes(), (out / "predictions.csv").read_bytes(), capsys.readouterr().err


def test_an_evaluation_from_the_cache_writes_the_same_files_as_one_that_fits(tiny_run, learnable, tmp_path, capsys):
    fresh = _evaluated(tiny_run[0], learnable, tmp_path / "fresh", None, capsys)
    kept = _evaluated(tiny_run[0], learnable, tmp_path / "kept", tmp_path / "cache", capsys)
    read = _evaluated(tiny_run[0], learnable, tmp_path / "read", tmp_path / "cache", capsys)
    assert "fitting gradient boosting" in fresh[2] and "baselines kept in" in kept[2]
    assert "baselines read from the cache" in read[2] and "fitting gradient boosting" not in read[2]
    assert fresh[:2] == kept[:2] == read[:2]  # metrics.json and every method's predictions, byte for byte
    entries = list((tmp_path / "cache" / "baselines").iterdir())
    assert len(entries) == 1 and entries[0].suffix == ".pickle"  # no temporary file left beside it
    assert json.loads(read[0])["baselines"]["gradient_boosting"]["presence_auc"] is not None


def test_a_damaged_or_foreign_entry_is_fitted_again_and_replaced(tiny_run, learnable, tmp_path, capsys):
    cache = tmp_path / "cache"
    first = _evaluated(tiny_run[0], learnable, tmp_path / "e0", cache, capsys)
    (entry,) = (cache / "baselines").iterdir()
    whole = entry.read_bytes()
    for damage, said in ((whole[: len(whole) // 2], "unreadable"), (pickle.dumps({"not": "baselines"}), "not a baselines entry")):
        entry.write_bytes(damage)
        again = _evaluated(tiny_run[0], learnable, tmp_path / "e1", cache, capsys)
        assert said in again[2] and "fitting gradient boosting" in again[2] and again[:2] == first[:2]
        assert isinstance(pickle.loads(entry.read_bytes()), Baselines)  # replaced by a whole entry


def test_an_unwritable_cache_costs_only_the_time(tiny_run, learnable, tmp_path, capsys):
    blocked = tmp_path / "a_file"
    blocked.write_text("")  # a file where the cache folder would go
    first = _evaluated(tiny_run[0], learnable, tmp_path / "e0", None, capsys)
    again = _evaluated(tiny_run[0], learnable, tmp_path / "e1", blocked, capsys)
    assert "baselines not cached" in again[2] and again[:2] == first[:2]


def test_the_key_follows_everything_the_fit_sees(monkeypatch):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(40, 7)).astype(np.float32)
    cracked = rng.random(40) < 0.5
    depth, web = rng.random(40), rng.integers(0, 8, 40)
    key = baseline_key(x, cracked, depth, web)
    assert baseline_key(x.copy(), cracked.copy(), depth.copy(), web.copy()) == key  # bytes, not identity
    assert baseline_key(np.asfortranarray(x), cracked, depth, web) == key  # the values, not the memory order
    one_ulp = x.copy()
    one_ulp[3, 2] = np.nextafter(one_ulp[3, 2], np.float32(np.inf))
    flipped = cracked.copy()
    flipped[0] = ~flipped[0]
    moved = [baseline_key(one_ulp, cracked, depth, web), baseline_key(x, flipped, depth, web),
             baseline_key(x.astype(np.float64), cracked, depth, web), baseline_key(x, cracked, depth, (web + 1) % 8),
             baseline_key(x[:, :6], cracked, depth, web)]
    monkeypatch.setitem(baselines.LOGISTIC, "C", 0.1)
    moved.append(baseline_key(x, cracked, depth, web))
    monkeypatch.undo()
    monkeypatch.setattr(numerics, "blas_core", lambda: "SkylakeX")  # a fit under other BLAS kernels
    moved.append(baseline_key(x, cracked, depth, web))
    assert len(set(moved) | {key}) == len(moved) + 1


def test_without_a_cache_nothing_is_kept(monkeypatch, tmp_path):
    calls = []
    monkeypatch.setattr(baselines, "fit_baselines", lambda *a, **k: calls.append(a) or "fitted")
    assert cached_baselines(np.zeros((4, 2)), np.array([0, 1, 0, 1], bool), np.zeros(4), np.zeros(4, int), None) == "fitted"
    assert len(calls) == 1 and not any(tmp_path.iterdir())


def test_the_default_cache_folder(monkeypatch, tmp_path):
    monkeypatch.setenv("CRANKCRACK_CACHE", str(tmp_path / "mine"))
    assert default_cache() == tmp_path / "mine"
    monkeypatch.delenv("CRANKCRACK_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_cache() == tmp_path / "xdg" / "crankcrack"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_cache() == tmp_path / "home" / ".cache" / "crankcrack"


def test_the_cli_keeps_the_baselines_in_the_default_cache_unless_told_not_to(tiny_run, learnable, tmp_path, monkeypatch):
    monkeypatch.setenv("CRANKCRACK_CACHE", str(tmp_path / "cache"))
    args = ["evaluate", "--model", str(tiny_run[0] / "model.pt"), "--data", str(learnable), "--resamples", "5", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "e0"), "--no-baseline-cache"]) == 0
    assert not (tmp_path / "cache").exists()
    assert main([*args, "--out", str(tmp_path / "e1")]) == 0
    assert len(list((tmp_path / "cache" / "baselines").iterdir())) == 1
    assert main([*args, "--out", str(tmp_path / "e2"), "--baseline-cache", str(tmp_path / "other")]) == 0
    assert len(list((tmp_path / "other" / "baselines").iterdir())) == 1
    for name in ("metrics.json", "predictions.csv"):
        assert len({(tmp_path / e / name).read_bytes() for e in ("e0", "e1", "e2")}) == 1
    with pytest.raises(SystemExit):
        main([*args, "--out", str(tmp_path / "e3"), "--no-baseline-cache", "--baseline-cache", str(tmp_path / "x")])
