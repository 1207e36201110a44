"""Several runs on one split as one model (learn/ensemble.py), read by evaluate and diagnose.

Expected values are the members' own outputs, each computed through learn.train.load_model and
predict as a single run is scored, never through the ensemble code under test."""

import dataclasses
import json
import math
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from learn.data import Normalizer, model_inputs, read_features, read_table
from learn.ensemble import load_predictor, make_ensemble
from learn.evaluate import evaluate
from learn.metrics import METRIC_KEYS
from learn.train import load_model, predict, train
from simulate.cli import main
from simulate.errors import InputError

from .conftest import TINY


@pytest.fixture(scope="module")
def members(tiny_run, learnable, tmp_path_factory):
    """Three runs on the tiny run's split: it, another start of it, and one that reads crank-angle phases."""
    tmp = tmp_path_factory.mktemp("members")
    other, crank = tmp / "other", tmp / "crank"
    train(learnable, other, dataclasses.replace(TINY, init_seed=4), progress=False)
    train(learnable, crank, dataclasses.replace(TINY, epochs=5, phase_inputs="crank_angle"), progress=False)
    return [tiny_run[0], other, crank]


def _run_outputs(run, learnable, rows):
    """One run's raw outputs on file rows, as a single run is scored."""
    model, ckpt = load_model(run / "model.pt")
    t = read_table(learnable)
    pos = np.searchsorted(t.index, rows)
    x = read_features(learnable, rows, ckpt["relative_levels"], absolute=ckpt["absolute_levels"],
                      hz_step=ckpt["hz_step_hz"], phases=ckpt["phase_inputs"])
    return predict(model, *Normalizer.from_state(ckpt["normalizer"]).apply(x, t.rpm[pos])), ckpt


def _softmax(z):
    e = np.exp(z - z.max(axis=1, keepdims=True))
    return e / e.sum(axis=1, keepdims=True)


def test_a_single_run_read_as_a_predictor_gives_its_own_outputs(tiny_run, learnable):
    run = tiny_run[0]
    rows = np.load(run / "split.npz")["test"]
    expected, _ = _run_outputs(run, learnable, rows)
    p = load_predictor(run / "model.pt")
    got = p.outputs_from_file(learnable, rows, read_table(learnable).rpm[np.searchsorted(read_table(learnable).index, rows)])
    assert len(p.members) == 1
    for key in ("presence", "depth", "location"):
        assert np.array_equal(got[key], expected[key])


def test_ensemble_is_the_mean_of_its_members_calibrated_on_validation(members, learnable, tmp_path):
    summary = make_ensemble(members, tmp_path / "ens", progress=False)
    p = load_predictor(tmp_path / "ens" / "model.pt")
    assert len(p.members) == 3 and len(summary["members"]) == 3
    split = np.load(members[0] / "split.npz")
    assert all(np.array_equal(np.load(tmp_path / "ens" / "split.npz")[k], split[k]) for k in split.files)
    t = read_table(learnable)
    for part in ("test", "validation"):
        rows = split[part]
        outs = [_run_outputs(run, learnable, rows)[0] for run in members]
        got = p.outputs_from_file(learnable, rows, t.rpm[np.searchsorted(t.index, rows)])
        assert np.allclose(got["presence"], np.mean([o["presence"] for o in outs], 0), atol=1e-6)
        assert np.allclose(got["depth"], np.mean([o["depth"] for o in outs], 0), atol=1e-6)
        assert np.allclose(_softmax(got["location"]), np.mean([_softmax(o["location"]) for o in outs], 0), atol=1e-6)
    # Calibrated on the validation split: the temperature minimises the NLL of the mean logit there,
    # and the conformal interval covers at least ⌈0.9 (n + 1)⌉ of n cracked validation samples.
    pos = np.searchsorted(t.index, split["validation"])
    y, z = t.cracked[pos].astype(float), got["presence"].astype(float)
    nll = lambda temp: float(np.mean(np.logaddexp(0.0, z / temp) - y * z / temp))
    temp, margin = p.ckpt["temperature"], p.ckpt["depth_interval_margin"]
    assert nll(temp) <= min(nll(temp * 1.2), nll(temp / 1.2)) + 1e-9
    c = t.cracked[pos]
    d, q = t.depth[pos][c], got["depth"][c]
    covered = np.sum((d >= q[:, 0] - margin - 1e-7) & (d <= q[:, 2] + margin + 1e-7))  # the largest score sits on the edge
    assert covered >= min(c.sum(), math.ceil(0.9 * (c.sum() + 1)))
    # The same runs give the same ensemble, to the bit.
    make_ensemble(members, tmp_path / "again", progress=False)
    a, b = (torch.load(tmp_path / d / "model.pt", weights_only=True) for d in ("ens", "again"))
    assert (a["temperature"], a["depth_interval_margin"]) == (b["temperature"], b["depth_interval_margin"])
    assert all(torch.equal(x, y) for ma, mb in zip(a["members"], b["members"])
               for x, y in zip(ma["state_dict"].values(), mb["state_dict"].values()))


def test_evaluate_and_diagnose_read_an_ensemble_as_one_model(members, learnable, tmp_path, capsys):
    ens = tmp_path / "ens"
    assert main(["ensemble", *map(str, members[:2]), "--out", str(ens)]) == 0
    printed = capsys.readouterr().out
    assert "ensemble" in printed and str(members[1]) in printed
    assert main(["info", str(ens / "model.pt"), "--json"]) == 0  # what it is made of, as `info` tells it
    told = json.loads(capsys.readouterr().out)
    assert (told["kind"], told["members"]) == ("ensemble", 2)
    assert told["member_runs"] == [str(Path(r).resolve()) for r in members[:2]]
    for run in members[:2]:  # its digest is of its members' weights together, not of either one
        assert main(["info", str(Path(run) / "model.pt"), "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["weights_sha256"] != told["weights_sha256"]
    m = evaluate(ens / "model.pt", learnable, tmp_path / "eval", resamples=20, progress=False, figures=False)
    assert set(METRIC_KEYS) <= set(m["model"]) and m["model"]["presence_auc"] > 0.75
    assert m["test"]["simulations"] == np.load(members[0] / "split.npz")["test"].size  # the run's test split
    # diagnose: a clean record of sample 0, the members' mean logit over the ensemble's temperature.
    with h5py.File(learnable, "r") as f:
        sig, rpm = f["signals"][0].astype(float), float(f["params/rpm"][0])
        lines = f["spectra"][0].astype(float)
        channels = [c.decode() if isinstance(c, bytes) else str(c) for c in f["axes/channel"][:]]
    fs = sig.shape[1] * rpm / 120.0
    np.savez(tmp_path / "rec.npz", sample_rate_hz=fs, **{c: np.tile(sig[i], 3) for i, c in enumerate(channels)})
    assert main(["diagnose", "--model", str(ens / "model.pt"), "--signal", str(tmp_path / "rec.npz"),
                 "--rpm", str(rpm), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    logits = []
    for run in members[:2]:
        model, ckpt = load_model(run / "model.pt")
        x, r = Normalizer.from_state(ckpt["normalizer"]).apply(model_inputs(lines[None], True, rpm=np.array([rpm])),
                                                                np.array([rpm]))
        logits.append(float(predict(model, x, r)["presence"][0]))
    temp = torch.load(ens / "model.pt", weights_only=True)["temperature"]
    assert d["model_runs"] == 2
    assert d["presence_probability"] == pytest.approx(1.0 / (1.0 + math.exp(-np.mean(logits) / temp)), abs=1e-3)
    # An ensemble with a crank-angle member reads phases from a record that starts at cycle angle 0.
    mixed = tmp_path / "mixed"
    make_ensemble(members, mixed, progress=False)
    assert main(["diagnose", "--model", str(mixed / "model.pt"), "--signal", str(tmp_path / "rec.npz"),
                 "--rpm", str(rpm), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["model_runs"] == 3


def test_ensemble_refuses_runs_that_are_not_one_model(members, learnable, tmp_path, capsys):
    other_split = tmp_path / "split1"
    train(learnable, other_split, dataclasses.replace(TINY, epochs=2, seed=4), progress=False)
    cases = [([members[0]], "at least two runs"),
             ([members[0], members[0]], "named twice"),
             ([members[0], other_split], "another train split"),
             ([members[0], tmp_path], "no model.pt"),
             ]
    for runs, message in cases:
        with pytest.raises(InputError, match=message):
            make_ensemble(runs, tmp_path / "e", progress=False)
    make_ensemble(members[:2], tmp_path / "e", progress=False)
    with pytest.raises(InputError, match="named twice"):  # RUN/model.pt is the run RUN
        make_ensemble([members[0], members[0] / "model.pt"], tmp_path / "e3", progress=False)
    by_file = make_ensemble([members[0] / "model.pt", members[1] / "model.pt"], tmp_path / "e4", progress=False)
    assert by_file["temperature"] == torch.load(tmp_path / "e" / "model.pt", weights_only=True)["temperature"]
    with pytest.raises(InputError, match="itself an ensemble"):
        make_ensemble([members[0], tmp_path / "e"], tmp_path / "e2", progress=False)
    with pytest.raises(InputError, match="an ensemble of 2 runs"):
        load_model(tmp_path / "e" / "model.pt")
    # Another training file: the same protocol's file with one sample's lines changed.
    moved = tmp_path / "moved.h5"
    moved.write_bytes(learnable.read_bytes())
    with h5py.File(moved, "r+") as f:
        f["spectra"][0] = f["spectra"][0] * 1.5
    foreign = tmp_path / "foreign"
    train(moved, foreign, dataclasses.replace(TINY, epochs=2), progress=False)
    with pytest.raises(InputError, match="dataset_sha256"):
        make_ensemble([members[0], foreign], tmp_path / "e3", progress=False)
    assert not (tmp_path / "e3").exists()
    # From the command line: one line naming the problem, exit code 2.
    assert main(["ensemble", str(members[0]), str(other_split), "--out", str(tmp_path / "e4")]) == 2
    err = capsys.readouterr().err.strip()
    assert "another train split" in err and len(err.splitlines()) == 1
