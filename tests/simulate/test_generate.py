"""Dataset generation (simulate/generate.py, dataset.py): determinism across workers, schedulers and
a SIGKILL + resume; refusal of bad files; the noise model."""

import dataclasses
import json
import math
import os
import platform
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from simulate.cli import main
from simulate.dataset import FAILED, OK, Stored, open_dataset, read
from simulate.errors import InputError
from simulate.generate import add_noise, generate, journal_path
from simulate.protocol import load_config

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ROOT / "data" / "configs" / "smoke.toml"
COMPARED = ("spectra", "labels", "params")  # bit-identical contract (meta holds CPU times)


def contents(path) -> dict:
    out = {}
    with h5py.File(path, "r") as f:
        def take(name, obj):
            if isinstance(obj, h5py.Dataset) and name.split("/")[0] in COMPARED:
                out[name] = obj[()]
        f.visititems(take)
        out["meta/status"] = f["meta/status"][()]
        out["meta/failure_reason"] = f["meta/failure_reason"][()]
    return out


def assert_identical(a: dict, b: dict):
    assert a.keys() == b.keys()
    for key in a:
        x, y = a[key], b[key]
        if x.dtype.kind == "f":
            assert x.tobytes() == y.tobytes(), key  # bit for bit, NaNs included
        else:
            assert np.array_equal(x, y), key


@pytest.fixture(scope="module")
def smoke_config():
    return load_config(SMOKE)


@pytest.fixture(scope="module")
def serial_run(smoke_config, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "smoke.h5"
    summary = generate(smoke_config, out, workers=1, progress=False)
    return out, summary


def test_smoke_file_is_complete_and_self_describing(serial_run, smoke_config):
    out, summary = serial_run
    assert summary["ok"] + summary["failed"] == smoke_config.samples and summary["ok"] >= 10
    assert not journal_path(out).exists()  # removed once complete
    with open_dataset(out) as f:
        n, k = smoke_config.samples, smoke_config.half_orders
        assert f["spectra"].shape == (n, len(smoke_config.channels), k)
        assert f["spectra"].dtype == np.float32 and f["spectra"].fletcher32
        assert f["spectra"].compression == "gzip" and f["spectra"].shuffle
        assert f["spectra"].dims[2][0].name == "/axes/half_order"
        assert list(f["axes/half_order"][[0, -1]]) == [1, k]
        assert f.attrs["config_toml"] == SMOKE.read_text()
        numerics = json.loads(f.attrs["numerics"])  # the bits' provenance (simulate/numerics.py)
        assert numerics["numpy"] == np.__version__ and numerics["machine"] == platform.machine()
        assert f["params/rpm"].attrs["units"] == "rev/min"
        status = f["meta/status"][:]
        ok = status == OK
        cracked = f["labels/crack_present"][:] == 1
        depth = f["labels/depth_ratio"][:]
        assert np.all(depth[~cracked] == 0) and np.all((depth[cracked] >= 0.05) & (depth[cracked] <= 0.5))
        assert set(f["labels/crack_element"][cracked]) <= {16, 23}
        assert np.all(f["labels/web_index"][~cracked] == -1)
        spectra = f["spectra"][:]
        assert np.all(np.isfinite(spectra[ok])) and np.all(np.isnan(spectra[status == FAILED]))
        # Healthy and cracked samples both come from the crack-element mesh (no discretisation leak).
        assert set(f["params/twin_element"][:]) <= {16, 23}
        snr = f["params/snr_db"][:]
        assert np.all((snr >= 20) & (snr <= 40))


def test_same_file_with_two_workers(serial_run, smoke_config, tmp_path):
    out = tmp_path / "two.h5"
    generate(smoke_config, out, workers=2, progress=False)
    assert_identical(contents(serial_run[0]), contents(out))


def test_same_file_on_a_dask_local_cluster(serial_run, smoke_config, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        out = tmp_path / "dask.h5"
        generate(smoke_config, out, scheduler=cluster.scheduler_address, progress=False)
    assert_identical(contents(serial_run[0]), contents(out))


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc; empty elsewhere)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


def _running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_sigkill_mid_run_then_rerun_completes_the_same_file(serial_run, tmp_path):
    out = tmp_path / "killed.h5"
    cmd = [sys.executable, "-m", "simulate.cli", "generate", str(SMOKE), "--out", str(out), "--quiet", "--workers", "2"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    journal = journal_path(out)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if journal.is_dir() and any(journal.glob("chunk_*.npz")):
            break
        time.sleep(0.02)
    assert proc.poll() is None, proc.stderr.read().decode()
    workers = _children(proc.pid)
    assert len(workers) >= 2 or not Path("/proc").is_dir()  # the two workers (and the resource tracker)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    # Its workers end too (simulate/workers.py), instead of blocking for ever on a result nobody reads.
    deadline = time.time() + 30
    while time.time() < deadline and any(map(_running, workers)):
        time.sleep(0.1)
    left = [w for w in workers if _running(w)]
    for w in left:
        os.kill(w, signal.SIGKILL)
    assert not left, f"workers {left} outlived the killed run"
    # What the kill left is refused by readers: marked unfinished, or damaged when the kill landed
    # inside an HDF5 write (CI saw it once); the rerun rebuilds the file from the journal either way.
    with pytest.raises(InputError, match="incomplete dataset|damaged dataset") as refused:
        open_dataset(out).close()
    if "incomplete dataset" in str(refused.value):
        open_dataset(out, allow_incomplete=True).close()
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert not journal.exists()
    assert_identical(contents(serial_run[0]), contents(out))
    # Finished: a rerun has nothing to do; --resume of a missing run is a clear error.
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0 and "already complete" in again.stdout


def test_resume_rebuilds_a_damaged_file_from_the_journal(serial_run, smoke_config, tmp_path, monkeypatch):
    import simulate.generate as gen

    out = tmp_path / "crash.h5"
    real = gen.simulate_chunk
    calls = []

    def crash_after_one(config, number, store_signals=False):
        if calls:
            raise KeyboardInterrupt  # the run dies after its first chunk
        calls.append(number)
        return real(config, number, store_signals)

    monkeypatch.setattr(gen, "simulate_chunk", crash_after_one)
    with pytest.raises(KeyboardInterrupt):
        generate(smoke_config, out, progress=False)
    monkeypatch.setattr(gen, "simulate_chunk", real)
    out.write_bytes(b"\0" * 100)  # the HDF5 file is wrecked; the journal is not
    summary = generate(smoke_config, out, resume=True, progress=False)
    assert summary["simulated_this_run"] == smoke_config.samples - smoke_config.chunk_size
    assert_identical(contents(serial_run[0]), contents(out))


def test_resume_refuses_a_journal_that_this_code_does_not_reproduce(smoke_config, tmp_path, capsys):
    # Same config digest, other numbers: what a run started by other code (another solver) leaves.
    # The resume simulates one journaled chunk again and must refuse rather than mix the two.
    import simulate.generate as gen

    out = tmp_path / "mixed.h5"
    journal = journal_path(out)
    journal.mkdir()
    (journal / gen._JOURNAL_ID).write_text(f"{smoke_config.digest} signals=0\n")
    _, arrays = gen.simulate_chunk(smoke_config, 0)
    arrays["spectra"] = np.nextafter(arrays["spectra"], np.inf)  # one ulp: another code's rounding
    gen._save_chunk(journal, 0, arrays)
    cmd = ["generate", str(SMOKE), "--out", str(out), "--workers", "1", "--quiet", "--no-store-phases"]  # as journaled
    assert main(cmd) == 2
    err = capsys.readouterr().err.strip()
    assert "chunk 0 simulated again gives other spectra" in err and "\n" not in err
    with pytest.raises(InputError, match="incomplete dataset"):  # nothing was made to look complete
        open_dataset(out).close()


def test_resume_refuses_another_config(serial_run, tmp_path):
    cfg = tmp_path / "other.toml"
    cfg.write_text(SMOKE.read_text().replace("seed = 7", "seed = 8").replace(
        '"../crankshafts/', f'"{ROOT}/data/crankshafts/'))
    out = tmp_path / "x.h5"
    journal_path(out).mkdir()
    (journal_path(out) / "config.sha256").write_text("something else\n")
    with pytest.raises(InputError, match="another config"):
        generate(load_config(cfg), out, progress=False)
    with pytest.raises(InputError, match="nothing to resume"):
        generate(load_config(cfg), tmp_path / "none.h5", resume=True, progress=False)
    with pytest.raises(InputError, match="exists"):  # a complete file of another protocol
        import shutil

        shutil.copy(serial_run[0], tmp_path / "taken.h5")
        generate(load_config(cfg), tmp_path / "taken.h5", progress=False)


# ----------------------------------------------------------------------------- bad files


def test_reader_refuses_foreign_damaged_and_corrupted_files(serial_run, tmp_path):
    text = tmp_path / "notes.h5"
    text.write_text("not hdf5")
    with pytest.raises(InputError, match="not a readable HDF5 file"):
        open_dataset(text)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["spectra"] = np.zeros(3)
    with pytest.raises(InputError, match="not a crankcrack dataset"):
        open_dataset(foreign)
    with pytest.raises(InputError, match="no such dataset file"):
        open_dataset(tmp_path / "missing.h5")
    newer = tmp_path / "newer.h5"
    newer.write_bytes(serial_run[0].read_bytes())
    with h5py.File(newer, "r+") as f:
        f.attrs["schema_version"] = 99
    with pytest.raises(InputError, match="schema version 99"):
        open_dataset(newer)
    # Flip bytes inside the compressed spectra: the checksum turns it into a clear error.
    corrupt = tmp_path / "corrupt.h5"
    data = bytearray(serial_run[0].read_bytes())
    with h5py.File(serial_run[0], "r") as f:
        offset = f["spectra"].id.get_chunk_info(0).byte_offset
    for i in range(offset + 20, offset + 60):
        data[i] ^= 0xFF
    corrupt.write_bytes(bytes(data))
    with open_dataset(corrupt) as f:
        with pytest.raises(InputError, match="corrupted data in 'spectra'"):
            read(f, "spectra")


def test_generate_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "typo.toml"
    bad.write_text(SMOKE.read_text().replace("rpm_jitter", "rpm_jiter").replace(
        '"../crankshafts/', f'"{ROOT}/data/crankshafts/'))
    assert main(["generate", str(bad), "--out", str(tmp_path / "a.h5")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "rpm_jiter" in err and "unknown key" in err
    assert main(["generate", str(SMOKE), "--out", str(tmp_path / "nodir" / "a.h5")]) == 2
    assert "does not exist" in capsys.readouterr().err
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = 1
    assert main(["generate", str(SMOKE), "--out", str(foreign)]) == 2
    assert "not a crankcrack dataset" in capsys.readouterr().err
    assert not journal_path(foreign).exists()


# ----------------------------------------------------------------------------- noise


def test_noise_power_follows_the_healthy_twin_not_the_run():
    rng = np.random.default_rng(0)
    healthy = np.abs(rng.standard_normal((2, 400))) + 0.1
    cracked = healthy * 3.0  # a run with much more energy than its healthy twin
    snr = 25.0
    trials = []
    for i in range(200):
        noisy, rms = add_noise(np.zeros_like(healthy), healthy, snr, np.random.default_rng(i))
        trials.append(0.5 * np.sum(noisy**2, axis=1))  # noise power alone
        _, rms_cracked = add_noise(cracked, healthy, snr, np.random.default_rng(i))
        assert np.array_equal(rms, rms_cracked)
    expected = 0.5 * np.sum(healthy**2, axis=1) / 10 ** (snr / 10)
    assert np.allclose(np.mean(trials, axis=0), expected, rtol=0.02)
    same, zero = add_noise(healthy, healthy, math.nan, np.random.default_rng(1))
    assert np.array_equal(same, healthy) and np.all(zero == 0)


def test_samples_override_gives_the_first_samples_of_the_full_run(serial_run, tmp_path, capsys):
    out = tmp_path / "first8.h5"
    assert main(["generate", str(SMOKE), "--out", str(out), "--samples", "8", "--quiet"]) == 0
    capsys.readouterr()
    full, part = contents(serial_run[0]), contents(out)
    assert_identical(part, {key: value[:8] for key, value in full.items()})
    with h5py.File(out, "r") as f, h5py.File(serial_run[0], "r") as g:
        assert f.attrs["config_sha256"] != g.attrs["config_sha256"]  # a resume cannot mix them


def test_reuse_grows_a_prefix_into_the_same_file_as_a_fresh_run(serial_run, tmp_path, capsys, monkeypatch):
    first = tmp_path / "first8.h5"
    assert main(["generate", str(SMOKE), "--out", str(first), "--samples", "8", "--quiet"]) == 0
    import simulate.generate as gen

    simulated = []
    real = gen.simulate_chunk
    monkeypatch.setattr(gen, "simulate_chunk", lambda c, n, s=False: simulated.append(n) or real(c, n, s))
    grown = tmp_path / "grown.h5"
    assert main(["generate", str(SMOKE), "--out", str(grown), "--reuse", str(first), "--workers", "1", "--quiet"]) == 0
    assert simulated == [0, 2]  # chunk 0 re-simulated as the check, chunk 2 new; chunk 1 copied
    assert_identical(contents(grown), contents(serial_run[0]))
    with h5py.File(grown, "r") as f, h5py.File(serial_run[0], "r") as g:
        assert f.attrs["config_sha256"] == g.attrs["config_sha256"] and f.attrs["complete"]
    capsys.readouterr()


def test_reuse_takes_the_chunks_of_an_unfinished_run(serial_run, tmp_path, capsys, monkeypatch):
    # A full run stopped after chunks 0 and 1: its journal is what a kill leaves (generate()'s own
    # chunk writer, identity file first). A --samples 8 prefix reuses both, simulating only chunk 0
    # again as the check, and equals the full run's first 8 samples bit for bit.
    import simulate.generate as gen

    config = load_config(SMOKE)
    running = tmp_path / "running.h5"
    journal = journal_path(running)
    journal.mkdir()
    stored = Stored(phases=True)  # generate's default
    (journal / gen._JOURNAL_ID).write_text(f"{config.digest} {stored.identity}\n")
    for n in (0, 1):
        gen._save_chunk(journal, n, gen.simulate_chunk(config, n, stored)[1])
    simulated = []
    real = gen.simulate_chunk
    monkeypatch.setattr(gen, "simulate_chunk", lambda c, n, s=False: simulated.append(n) or real(c, n, s))
    prefix = tmp_path / "prefix8.h5"
    assert main(["generate", str(SMOKE), "--samples", "8", "--out", str(prefix), "--reuse", str(running),
                 "--workers", "1", "--quiet"]) == 0
    assert simulated == [0]
    full = contents(serial_run[0])
    assert_identical(contents(prefix), {key: value[:8] for key, value in full.items()})
    assert sorted(p.name for p in journal.glob("chunk_*.npz")) == ["chunk_0000000.npz", "chunk_0000001.npz"]
    # an unfinished run of another sample count (here: a --samples 4 run) is refused in one line
    (journal / gen._JOURNAL_ID).write_text(f"{dataclasses.replace(config, samples=4).digest} {stored.identity}\n")
    assert main(["generate", str(SMOKE), "--samples", "8", "--out", str(tmp_path / "x.h5"), "--reuse",
                 str(running), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "its unfinished run" in err and "\n" not in err and not (tmp_path / "x.h5").exists()
    assert not journal_path(tmp_path / "x.h5").exists()  # a refused --reuse leaves no journal behind
    # ... unless the unfinished file says that is its sample count (a --samples run stopped before
    # the end): its journal's identity confirms it, and its chunks of full length are the same chunks
    with h5py.File(running, "w") as f:
        f.attrs["n_samples"] = 4
    simulated.clear()
    assert main(["generate", str(SMOKE), "--samples", "8", "--out", str(tmp_path / "y.h5"), "--reuse",
                 str(running), "--workers", "1", "--quiet"]) == 0
    assert simulated == [0, 1]  # chunk 0 (its one chunk) again as the check; chunk 1 was never in it
    assert_identical(contents(tmp_path / "y.h5"), {key: value[:8] for key, value in full.items()})
    with h5py.File(running, "w") as f:  # a count the journal's identity does not confirm is no help
        f.attrs["n_samples"] = 12
    (journal / gen._JOURNAL_ID).write_text(f"{dataclasses.replace(config, samples=5).digest} {stored.identity}\n")
    assert main(["generate", str(SMOKE), "--samples", "8", "--out", str(tmp_path / "z.h5"), "--reuse",
                 str(running), "--quiet"]) == 2
    assert "its unfinished run" in capsys.readouterr().err


def test_reuse_refuses_a_file_of_another_protocol_or_other_code(serial_run, tmp_path, capsys, monkeypatch):
    other = tmp_path / "other.toml"
    other.write_text(SMOKE.read_text().replace("seed = 7", "seed = 8").replace('"../crankshafts/', f'"{ROOT}/data/crankshafts/'))
    out = tmp_path / "x.h5"
    assert main(["generate", str(other), "--out", str(out), "--reuse", str(serial_run[0]), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--reuse" in err and "its config differs" in err and "\n" not in err
    import simulate.generate as gen

    real = gen.simulate_chunk

    def drifted(c, n, s=False):  # the code changed since the earlier file was made
        number, arrays = real(c, n, s)
        arrays["spectra"] = arrays["spectra"] * np.float32(1.0000001)
        return number, arrays
    monkeypatch.setattr(gen, "simulate_chunk", drifted)
    with pytest.raises(InputError, match=r"chunk 0 simulated again gives other spectra"):
        generate(load_config(SMOKE), tmp_path / "y.h5", reuse=serial_run[0], progress=False)


def test_unreachable_scheduler_is_one_line_and_leaves_no_file(tmp_path, capsys):
    out = tmp_path / "x.h5"
    assert main(["generate", str(SMOKE), "--out", str(out), "--scheduler", "tcp://127.0.0.1:9", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "cannot connect" in err and err.count("\n") == 0
    assert not out.exists() and not journal_path(out).exists()


def test_band_fixed_in_hz_leaves_nan_above_it_and_the_lines_below_unchanged(tmp_path):
    # spectra.max_hz = 1,000 Hz on the smoke protocol: a sample at n rpm carries the lines
    # k ≤ 1000·120/n, the rest NaN. Without noise, a healthy (linear) engine's line k answers only
    # load harmonic k (superposition), so its lines below the band equal the full-band run's.
    from simulate.generate import simulate_sample
    from simulate.protocol import band_lines, draw_sample

    text = SMOKE.read_text().replace("half_orders = 80", "half_orders = 80\nmax_hz = 1000.0")
    text = text.replace("../crankshafts/", f"{ROOT}/data/crankshafts/")
    (tmp_path / "band.toml").write_text(text)
    banded = dataclasses.replace(load_config(tmp_path / "band.toml"), snr_db_range=None)
    full = dataclasses.replace(load_config(SMOKE), snr_db_range=None)
    draws = [draw_sample(banded, i) for i in range(banded.samples)]
    healthy = next(d for d in draws if not d.cracked)
    cracked = next(d for d in draws if d.cracked)
    for draw in (healthy, cracked):
        got = simulate_sample(banded, draw)
        assert got["meta/status"] == OK
        n = band_lines(80, 1000.0, draw.rpm)
        assert 50 <= n < 80
        assert np.all(np.isfinite(got["spectra"][:, :n])) and np.all(np.isnan(got["spectra"][:, n:]))
    ref = simulate_sample(full, healthy)["spectra"]
    got = simulate_sample(banded, healthy)["spectra"]
    n = band_lines(80, 1000.0, healthy.rpm)
    assert np.max(np.abs(got[:, :n] - ref[:, :n]) / ref.max(axis=1, keepdims=True)) < 1e-9


def test_store_phases_keeps_the_spectra_and_holds_the_noisy_phasors(serial_run, smoke_config, tmp_path):
    """--store-phases adds spectra_phase and changes no other bit; its phases are those of the
    clean lines (read independently, from the FFT of the stored clean cycle) with the sample's own
    noise draw added as e^{iφ}·n (simulate.generate.add_noise), n rebuilt from the noise stream and
    the stored per-line noise level."""
    from simulate.protocol import draw_sample

    out = tmp_path / "phases.h5"
    generate(smoke_config, out, workers=1, store_signals=True, store_phases=True, progress=False)
    plain = contents(serial_run[0])
    with_phases = contents(out)
    assert_identical(plain, with_phases)  # spectra, labels and params: the same bits
    with h5py.File(out, "r") as f:
        assert f.attrs["store_phases"]
        phase, amp, signals = f["spectra_phase"][()], f["spectra"][()], f["signals"][()]
        rms = f["params/noise_line_rms"][()]
        status = f["meta/status"][()]
    assert np.all(np.isnan(phase) == np.isnan(amp))
    k = np.arange(1, amp.shape[2] + 1)
    checked = 0
    for i in np.flatnonzero(status == OK):
        clean = 2.0 * np.fft.rfft(signals[i].astype(np.float64), axis=-1)[:, k] / signals.shape[2]
        z = draw_sample(smoke_config, int(i)).noise_rng(smoke_config.seed).standard_normal((2,) + amp.shape[1:])
        noise = np.sqrt(0.5) * rms[i][:, None] * (z[0] + 1j * z[1])  # on the single-sided amplitude, E|n|² = rms²
        expected = np.exp(1j * np.angle(clean)) * (np.abs(clean) + noise)
        stored = amp[i] * np.exp(1j * phase[i])
        big = np.abs(clean) > 1e-3 * np.abs(clean).max(axis=1, keepdims=True)
        scale = np.broadcast_to(np.abs(clean).max(axis=1, keepdims=True), big.shape)
        assert np.all(np.abs(stored - expected)[big] < 1e-4 * scale[big]), i
        checked += 1
    assert checked >= 10


def test_a_samples_override_beyond_a_files_limit_is_one_line(tmp_path, capsys):
    assert main(["generate", str(SMOKE), "--out", str(tmp_path / "x.h5"), "--samples", "100000000", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "samples = 100,000,000: at most 10,000,000" in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_store_phases_is_part_of_a_runs_identity(serial_run, tmp_path, capsys):
    out = tmp_path / "p.h5"
    assert main(["generate", str(SMOKE), "--out", str(out), "--samples", "8", "--quiet"]) == 0
    with h5py.File(out, "r") as f:  # phases by default: the shipped training config reads them
        assert f.attrs["store_phases"] and "spectra_phase" in f
    capsys.readouterr()
    grown = tmp_path / "grown.h5"
    assert main(["generate", str(SMOKE), "--out", str(grown), "--reuse", str(out), "--quiet", "--no-store-phases"]) == 2
    assert "--store-phases setting differs" in capsys.readouterr().err
    assert main(["generate", str(SMOKE), "--out", str(out), "--samples", "8", "--quiet", "--no-store-phases"]) == 2
    assert f"made with another {Stored.SETTING}" in capsys.readouterr().err
    assert main(["generate", str(SMOKE), "--out", str(out), "--samples", "8", "--quiet", "--store-phases"]) == 0
    assert "already complete" in capsys.readouterr().out


def test_store_signatures_keeps_every_other_bit_and_each_cracked_samples_own_signature(serial_run, smoke_config,
                                                                                      tmp_path):
    """--store-signatures adds crack_signature and changes no other bit; a cracked sample's is what
    simulating its draw again on its own gives (simulate.generate.sample_signature, itself checked
    against two independent runs below), a healthy or failed sample's is NaN."""
    from threadpoolctl import threadpool_limits

    from simulate.generate import sample_signature
    from simulate.protocol import draw_sample

    out = tmp_path / "sig.h5"
    generate(smoke_config, out, workers=2, store_signatures=True, progress=False)
    assert_identical(contents(serial_run[0]), contents(out))  # spectra, phases, labels and params
    with h5py.File(out, "r") as f:
        assert f.attrs["store_signatures"] and Stored.of_file(f.attrs) == Stored(phases=True, signatures=True)
        sig, cracked = f["crack_signature"][()], f["labels/crack_present"][()] == 1
        ok, amp = f["meta/status"][()] == OK, f["spectra"][()]
    assert sig.dtype == np.complex64 and np.all(np.isnan(sig[~(cracked & ok)]))
    assert (cracked & ok).sum() >= 5
    for i in np.flatnonzero(cracked & ok):
        with threadpool_limits(1):  # as the generator's workers
            own = sample_signature(smoke_config, draw_sample(smoke_config, int(i)))[0]
        assert np.array_equal(sig[i], own, equal_nan=True), i
        assert np.array_equal(np.isnan(sig[i]), np.isnan(amp[i]))  # NaN exactly outside the band
        assert np.abs(sig[i][np.isfinite(sig[i])]).max() > 0  # a crack that opens moves its lines


def test_store_signatures_is_part_of_a_runs_identity(tmp_path, capsys):
    out = tmp_path / "s.h5"
    assert main(["generate", str(SMOKE), "--out", str(out), "--samples", "8", "--quiet"]) == 0
    with h5py.File(out, "r") as f:  # off by default
        assert not f.attrs["store_signatures"] and "crack_signature" not in f
    capsys.readouterr()
    assert main(["generate", str(SMOKE), "--out", str(tmp_path / "g.h5"), "--reuse", str(out), "--quiet",
                 "--store-signatures"]) == 2
    assert "--store-signatures setting differs" in capsys.readouterr().err
    assert main(["generate", str(SMOKE), "--out", str(out), "--samples", "8", "--quiet", "--store-signatures"]) == 2
    assert f"made with another {Stored.SETTING}" in capsys.readouterr().err


def test_sample_signature_is_the_cracked_lines_minus_the_same_engine_uncracked(smoke_config):
    """simulate.generate.sample_signature against two independent runs of one draw: cracked, and
    with the crack at depth 0 (the healthy twin: same engine, nuisances and speed)."""
    from simulate.fast import run_fast
    from simulate.generate import sample_signature
    from simulate.protocol import band_lines, draw_sample, sample_case

    draws = [draw_sample(smoke_config, i) for i in range(smoke_config.samples)]
    cracked = next(d for d in draws if d.cracked and d.depth_ratio > 0.15)
    n_band = band_lines(smoke_config.half_orders, smoke_config.max_hz, cracked.rpm, smoke_config.min_half_orders)

    def lines(draw):
        case = sample_case(smoke_config, draw)
        r = run_fast(case.crankshaft, case.engine, case.point, case.crack, case.settings, smoke_config.fast_settings)
        return np.array([2.0 * r.line_phasors[c][1: n_band + 1] for c in smoke_config.channels]), r

    z_crack, r = lines(cracked)
    z_twin, _ = lines(dataclasses.replace(cracked, cracked=False, depth_ratio=0.0))
    sig, index, steady = sample_signature(smoke_config, cracked)
    assert steady and sig.shape == (len(smoke_config.channels), smoke_config.half_orders)
    assert np.all(np.isnan(sig[:, n_band:]))
    scale = np.abs(z_crack).max(axis=1, keepdims=True)
    # Two Ritz bases (the twin's has no crack-dof corrections): equal to the reduction's accuracy.
    assert np.max(np.abs(sig[:, :n_band] - (z_crack - z_twin)) / scale) < 1e-5
    assert np.max(np.abs(sig[:, :n_band]) / scale) > 1e-3  # the crack does act
    assert np.allclose(index, [r.crack_index[c] for c in smoke_config.channels], rtol=1e-12)


def test_info_describes_a_file_from_what_it_holds(serial_run, smoke_config, tmp_path, monkeypatch, capsys):
    """`crankcrack info` on a finished file: its counts, ranges and hash as read from the file on
    their own; on an unfinished run's file: its progress and no hash; a foreign file: one line."""
    from simulate.dataset import dataset_hash

    out = serial_run[0]
    assert main(["info", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    with h5py.File(out, "r") as f:
        status, cracked = f["meta/status"][()], f["labels/crack_present"][()] == 1
        depth, rpm = f["labels/depth_ratio"][()], f["params/rpm"][()]
    ok = status == OK
    assert (d["samples"], d["ok"], d["failed"], d["pending"]) == (smoke_config.samples, ok.sum(), (status == FAILED).sum(), 0)
    assert (d["cracked"], d["healthy"]) == ((ok & cracked).sum(), (ok & ~cracked).sum())
    assert d["depth_ratio"] == [depth[ok & cracked].min(), depth[ok & cracked].max()]
    assert d["rpm"] == [rpm[ok].min(), rpm[ok].max()]
    assert d["complete"] and d["dataset_sha256"] == dataset_hash(out) and d["config_sha256"] == smoke_config.digest
    assert d["stored"] == {"phases": True, "signals": False, "signatures": False}
    assert d["channels"] == list(smoke_config.channels) and d["half_orders"] == smoke_config.half_orders
    assert main(["info", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"dataset sha256  {d['dataset_sha256']}" in text and "complete (" in text
    assert ok[[1, 4]].all()
    marked = tmp_path / "marked.h5"  # two failed samples, as a run records them
    marked.write_bytes(out.read_bytes())
    with h5py.File(marked, "r+") as f:
        f["meta/status"][[1, 4]] = FAILED
        f["meta/failure_reason"][1] = "SolverError: fast solver: not steady"
        f["meta/failure_reason"][4] = "SolverError: another"
    assert main(["info", str(marked), "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert (m["ok"], m["failed"], m["failure_reasons"]) == (d["ok"] - 2, 2, {"SolverError": 2})

    import simulate.generate as gen  # a run killed after its first chunk: the file it leaves

    real = gen.simulate_chunk
    calls = []

    def crash_after_one(config, number, stored=False):
        if calls:
            raise KeyboardInterrupt
        calls.append(number)
        return real(config, number, stored)

    monkeypatch.setattr(gen, "simulate_chunk", crash_after_one)
    with pytest.raises(KeyboardInterrupt):
        generate(smoke_config, tmp_path / "cut.h5", progress=False)
    assert main(["info", str(tmp_path / "cut.h5"), "--json"]) == 0
    cut = json.loads(capsys.readouterr().out)
    assert not cut["complete"] and cut["dataset_sha256"] is None
    assert (cut["chunks_done"], cut["ok"] + cut["failed"]) == (1, smoke_config.chunk_size)
    assert cut["pending"] == smoke_config.samples - smoke_config.chunk_size
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.zeros(2)
    assert main(["info", str(foreign)]) == 2
    err = capsys.readouterr().err
    assert "not a crankcrack dataset" in err and err.count("\n") == 1
