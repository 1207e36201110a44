"""simulate/signatures.py (`crankcrack signatures`): each cracked sample's clean crack signature,
the file's own sample (checked by its crack index), resumable, and refusing what is not its file."""

from pathlib import Path

import h5py
import numpy as np
import pytest
from threadpoolctl import threadpool_limits

import simulate.signatures as signatures
from simulate.cli import main
from simulate.dataset import OK, dataset_hash, open_dataset, read
from simulate.errors import InputError
from simulate.generate import generate, sample_signature
from simulate.protocol import draw_sample, load_config

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ROOT / "data" / "configs" / "smoke.toml"


@pytest.fixture(scope="module")
def smoke_file(tmp_path_factory):
    config = load_config(SMOKE)
    out = tmp_path_factory.mktemp("sig") / "smoke.h5"
    generate(config, out, workers=1, progress=False)
    return out, config


@pytest.fixture(scope="module")
def full_run(smoke_file, tmp_path_factory):
    data, config = smoke_file
    out = tmp_path_factory.mktemp("sigout") / "sig.npz"
    summary = signatures.make_signatures(data, config, out, max_depth=1.0, progress=False)
    return out, summary


def test_every_cracked_sample_gets_its_own_signature_and_the_files_hash(smoke_file, full_run):
    data, config = smoke_file
    out, summary = full_run
    with open_dataset(data) as f:
        ok = read(f, "meta/status") == OK
        cracked = read(f, "labels/crack_present") == 1
    expected_rows = np.flatnonzero(ok & cracked)  # every split, every depth up to 1
    assert expected_rows.size >= 3 and not summary["already_complete"]
    with np.load(out) as z:
        assert np.array_equal(z["rows"], expected_rows)
        assert str(z["dataset_sha256"]) == dataset_hash(data) and int(z["seed"]) == -1
        assert float(z["min_depth"]) == 0.0 and float(z["max_depth"]) == 1.0
        sigs = z["signatures"]
    assert sigs.dtype == np.complex64 and sigs.shape == (expected_rows.size, len(config.channels), config.half_orders)
    for i, row in enumerate(expected_rows):  # the generator's own draw of that row, simulated on its own
        with threadpool_limits(1):  # as the generator's workers: BLAS threads change the last bits
            own = sample_signature(config, draw_sample(config, int(row)))[0]
        assert np.array_equal(sigs[i], own, equal_nan=True)
    assert not signatures.journal_path(out).exists()
    again = signatures.make_signatures(data, config, out, max_depth=1.0, progress=False)
    assert again["already_complete"] and again["simulated_this_run"] == 0


def test_a_depth_range_takes_only_its_cracks(smoke_file, tmp_path):
    data, config = smoke_file
    with open_dataset(data) as f:
        ok, depth = read(f, "meta/status") == OK, read(f, "labels/depth_ratio")
        cracked = read(f, "labels/crack_present") == 1
    cut = float(np.median(depth[ok & cracked]))
    signatures.make_signatures(data, config, tmp_path / "deep.npz", min_depth=cut, max_depth=1.0, progress=False)
    with np.load(tmp_path / "deep.npz") as z:
        assert np.array_equal(z["rows"], np.flatnonzero(ok & cracked & (depth > cut)))


def test_a_killed_run_resumes_from_its_journal_and_loses_nothing(smoke_file, full_run, tmp_path, monkeypatch):
    data, config = smoke_file
    out = tmp_path / "sig.npz"
    monkeypatch.setattr(signatures, "BLOCK", 2)
    real_save = signatures._save_block

    def save_then_die(journal, number, sigs):
        real_save(journal, number, sigs)
        raise KeyboardInterrupt  # killed right after the first block reached the journal

    monkeypatch.setattr(signatures, "_save_block", save_then_die)
    with pytest.raises(KeyboardInterrupt):
        signatures.make_signatures(data, config, out, max_depth=1.0, progress=False)
    assert not out.exists()  # nothing that looks complete
    journal = signatures.journal_path(out)
    assert len(list(journal.glob("block_*.npy"))) == 1
    (journal / "block_000001.npy").write_bytes(b"cut short")  # a block the crash left half-written
    monkeypatch.setattr(signatures, "_save_block", real_save)
    summary = signatures.make_signatures(data, config, out, max_depth=1.0, progress=False)
    assert summary["simulated_this_run"] == summary["signatures"] - 2
    with np.load(out) as z, np.load(full_run[0]) as whole:
        for key in ("rows", "signatures", "dataset_sha256", "seed", "max_depth"):
            assert np.array_equal(z[key], whole[key], equal_nan=key == "signatures")
    assert not journal.exists()


def test_refusals_are_one_line_naming_what_is_wrong(smoke_file, full_run, tmp_path, capsys):
    data, config = smoke_file
    other = tmp_path / "other.toml"  # the same protocol but for one value: not the file's
    other.write_text(SMOKE.read_text().replace("seed = 7", "seed = 8").replace('"../crankshafts/',
                                                                               f'"{ROOT}/data/crankshafts/'))
    with pytest.raises(InputError, match="its protocol is not the one that made"):
        signatures.make_signatures(data, load_config(other), tmp_path / "x.npz", progress=False)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.zeros(3)
    with pytest.raises(InputError, match="not a crankcrack dataset"):
        signatures.make_signatures(foreign, config, tmp_path / "x.npz", progress=False)
    with pytest.raises(InputError, match="--max-depth"):
        signatures.make_signatures(data, config, tmp_path / "x.npz", min_depth=0.3, max_depth=0.2, progress=False)
    with pytest.raises(InputError, match="exists"):  # another depth range's file is not overwritten
        signatures.make_signatures(data, config, full_run[0], max_depth=0.5, progress=False)
    journal = signatures.journal_path(tmp_path / "y.npz")
    journal.mkdir()
    (journal / "plan.json").write_text('{"dataset_sha256": "0"}')
    with pytest.raises(InputError, match="an unfinished run of another file"):
        signatures.make_signatures(data, config, tmp_path / "y.npz", progress=False)
    assert not list(tmp_path.glob("x.npz*"))
    # A file whose sample is not what this code and protocol make (its crack index) is refused by row.
    plan, full = signatures.plan_signatures(data, config, max_depth=1.0)
    with pytest.raises(InputError, match=f"row {plan.rows[0]}: not the file's sample"):
        signatures.signature_block(full, plan.rows[:1], plan.stored_index[:1] * 1.01)
    code = main(["signatures", str(data), "--config", str(other), "--out", str(tmp_path / "z.npz"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "--config" in err


def test_the_cli_writes_what_the_api_writes_with_two_workers(smoke_file, full_run, tmp_path, capsys):
    data, config = smoke_file
    out = tmp_path / "cli.npz"
    assert main(["signatures", str(data), "--config", str(SMOKE), "--out", str(out), "--max-depth", "1",
                 "--workers", "2", "--quiet"]) == 0
    assert "crack signatures" in capsys.readouterr().out
    with np.load(out) as z, np.load(full_run[0]) as whole:
        assert np.array_equal(z["signatures"], whole["signatures"], equal_nan=True)
        assert np.array_equal(z["rows"], whole["rows"])


def test_a_file_made_with_store_signatures_is_read_not_simulated_and_gives_the_same_file(full_run, tmp_path,
                                                                                        monkeypatch, capsys):
    """`generate --store-signatures` then `signatures`: the same NPZ, bit for bit, as simulating
    every crack again (full_run), with nothing simulated; a signature missing where the spectrum
    has lines (a damaged file) is one line."""
    config = load_config(SMOKE)
    data = tmp_path / "kept.h5"
    generate(config, data, workers=1, store_signatures=True, progress=False)

    def no_simulation(*args, **kwargs):
        raise AssertionError("simulated although the file keeps the signatures")

    monkeypatch.setattr(signatures, "signature_block", no_simulation)
    out = tmp_path / "read.npz"
    assert main(["signatures", str(data), "--config", str(SMOKE), "--out", str(out), "--max-depth", "1",
                 "--quiet"]) == 0
    assert "read from" in capsys.readouterr().out
    with np.load(out) as z, np.load(full_run[0]) as whole:
        for key in whole.files:
            assert np.array_equal(z[key], whole[key], equal_nan=z[key].dtype.kind in "fc"), key
    assert not signatures.journal_path(out).exists()
    plan, _ = signatures.plan_signatures(data, config, max_depth=1.0)
    assert plan.in_file
    assert np.array_equal(signatures.signatures_in_file(plan, window=3), signatures.signatures_in_file(plan),
                          equal_nan=True)  # any read window: the same rows
    with h5py.File(data, "r+") as f:
        row = int(plan.rows[1])
        f["crack_signature"][row] = np.full(f["crack_signature"].shape[1:], np.nan, np.complex64)
    assert main(["signatures", str(data), "--config", str(SMOKE), "--out", str(tmp_path / "bad.npz"),
                 "--max-depth", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"crack_signature of row {row} is missing" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "bad.npz").exists() and not signatures.journal_path(tmp_path / "bad.npz").exists()
    with h5py.File(data, "r+") as f:
        del f["crack_signature"]
    with pytest.raises(InputError, match="made with --store-signatures, but crack_signature is missing"):
        signatures.plan_signatures(data, config, max_depth=1.0)
