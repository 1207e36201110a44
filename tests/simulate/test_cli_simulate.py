"""`crankcrack simulate` and `crankcrack crack-sweep` as a user runs them."""

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from simulate.cli import main
from simulate.errors import InputError
from simulate.runfile import read_run

ROOT = Path(__file__).resolve().parents[2]
PAPER = str(ROOT / "data" / "crankshafts" / "paper_4cyl.toml")
SINGLE = str(ROOT / "data" / "crankshafts" / "single_cylinder.toml")


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "run.h5"
    plot = out.with_suffix(".png")
    argv = ["simulate", "--crankshaft", PAPER, "--rpm", "1500", "--crack", "16:0.2", "--cycles", "4",
            "--discard", "2", "--solver", "reference", "--out", str(out), "--plot", str(plot), "--json"]
    return argv, out, plot


def test_simulate_json_file_and_plot(short_run, capsys):
    argv, out, plot = short_run
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    names = {"torsion", "axial", "bending_y", "bending_z", "bending_y_fixed", "bending_z_fixed"}
    assert set(summary["channels"]) == names
    for ch in summary["channels"].values():
        assert ch["crack_index"] > 0 and len(ch["top_lines"]) == 10
        assert set(ch["top_lines"][0]) == {"k", "frequency_hz", "amplitude"}
        amps = [t["amplitude"] for t in ch["top_lines"]]
        assert amps == sorted(amps, reverse=True)
    assert plot.stat().st_size > 10_000
    with read_run(out) as f:
        assert f.attrs["complete"] and f.attrs["point.speed_rpm"] == 1500.0
        assert f.attrs["crack.element"] == 16 and f.attrs["crack.depth_ratio"] == 0.2
        assert f.attrs["time_step_s"] == pytest.approx(5e-6)
        assert f["signals/torsion"].attrs["units"] == "rad/s^2"
        assert "pin_length_mm = 43.5" in f.attrs["crankshaft_toml"]
        assert "order = [1, 3, 4, 2]" in f.attrs["engine_toml"]
        assert f["signals/torsion"].shape == (2 * 16000,)
        k = f["spectra/half_order"][:]
        assert k[-1] == 240 and f["spectra/frequency_hz"][10] == pytest.approx(125.0)
        assert f["spectra/bending_z"].attrs["crack_index"] == pytest.approx(
            summary["channels"]["bending_z"]["crack_index"])
        assert f["spectra/torsion"].dims[0][0].name.endswith("half_order")
    # No temporary file left behind.
    assert [p.name for p in out.parent.iterdir() if p.name.startswith(".")] == []


def test_simulate_fast_solver_is_the_default(tmp_path, capsys):
    out = tmp_path / "fast.h5"
    argv = ["simulate", "--crankshaft", PAPER, "--rpm", "1500", "--crack", "16:0.2", "--out", str(out), "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["solver"] == "fast" and summary["steady_state"] and summary["cycles_simulated"] >= 2
    assert summary["switches"] > 0
    with read_run(out) as f:
        assert f.attrs["solver"] == "fast" and f.attrs["complete"]
        # The analysed cycle's signals: a whole number of samples per cycle (80 ms at 1500 rpm).
        n = f["signals/torsion"].shape[0]
        assert n * f.attrs["time_step_s"] == pytest.approx(0.08)
        assert f["spectra/half_order"][-1] == 240


def test_simulate_cutoff_widens_the_fast_solvers_basis(tmp_path, capsys):
    # --cutoff-hz keeps more closed-state modes: more Ritz vectors, the same operating point.
    sizes = []
    for extra in ([], ["--cutoff-hz", "40000"]):
        argv = ["simulate", "--crankshaft", PAPER, "--rpm", "1500", "--crack", "16:0.2",
                "--out", str(tmp_path / f"r{len(sizes)}.h5"), "--json", *extra]
        assert main(argv) == 0
        sizes.append(json.loads(capsys.readouterr().out)["ritz_vectors"])
    assert sizes[1] > sizes[0] > 0
    with read_run(tmp_path / "r1.h5") as f:  # the run file says how it was reduced
        assert f.attrs["fast.cutoff_hz"] == 40000.0 and f.attrs["fast.check_step_s"] == 1e-5
        assert f.attrs["reduced_size"] == sizes[1]


def test_simulate_pair_band_finds_the_switches_a_grid_step_hides(tmp_path, capsys):
    # Web 5 at a/h 0.2 and 3,000 rpm chatters: with the switch-pair probe off the 10 µs grid sees
    # fewer switches than with it (the default); the run file says which it was.
    counts = {}
    for band in ("0", None):
        argv = ["simulate", "--crankshaft", PAPER, "--rpm", "3000", "--crack", "5:0.2",
                "--out", str(tmp_path / f"r{band}.h5"), "--json", *(["--pair-band", band] if band else [])]
        assert main(argv) == 0
        summary = json.loads(capsys.readouterr().out)
        counts[band] = summary["switches"] / summary["cycles_simulated"]
        with read_run(tmp_path / f"r{band}.h5") as f:
            assert f.attrs["fast.pair_band_relative"] == (0.0 if band else 0.05)
    assert counts[None] > counts["0"]


@pytest.mark.parametrize("args,words", [
    (["--rpm", "-1500"], "--rpm"),
    (["--rpm", "0"], "--rpm"),
    (["--rpm", "1500", "--crack", "6:0.2"], "a pin element"),
    (["--rpm", "1500", "--crack", "99:0.2"], "no such element"),
    (["--rpm", "1500", "--crack", "16:0.95:1"], "--crack"),
    (["--rpm", "1500", "--crack", "16:1.5"], "must be in [0, 0.6]"),
    (["--rpm", "1500", "--crack", "16"], "ELEMENT:DEPTH"),
    (["--rpm", "1500", "--harmonics", "0"], "--harmonics"),
    (["--rpm", "1500", "--harmonics", "100000"], "--harmonics 100000: must be ≤ the 240 half-orders"),
    (["--rpm", "1500", "--plot", "/no/such/folder/p.png"], "--plot /no/such/folder/p.png: folder"),  # before any work
    (["--rpm", "1500", "--solver", "reference", "--out", "/no/such/folder/r.h5"], "--out /no/such/folder/r.h5: folder"),
    (["--rpm", "1500", "--plot", "spectra.txt"], "--plot spectra.txt: a figure file ends in one of"),
    (["--rpm", "nan"], "--rpm"),
    (["--rpm", "0.001"], "speed_rpm = 0.001: one engine cycle (120000 s) is 12,000,000,000 steps"),  # not 179 GiB
    (["--rpm", "0.001", "--solver", "reference"], "speed_rpm = 0.001: one engine cycle"),
    (["--rpm", "1500", "--solver", "reference", "--cycles", "100000000"], "cycles = 100000000: 99999994 analysed cycles"),  # not 46.6 TiB
    (["--rpm", "1500", "--cutoff-hz", "-5"], "--cutoff-hz"),
    (["--rpm", "1500", "--solver", "reference", "--cutoff-hz", "80000"], "--cutoff-hz"),
    (["--rpm", "1500", "--pair-band", "-0.1"], "--pair-band"),
    (["--rpm", "1500", "--pair-band", "1.5"], "--pair-band"),
    (["--rpm", "1500", "--pair-band", "nan"], "--pair-band"),
    (["--rpm", "1500", "--solver", "reference", "--pair-band", "0.05"], "--pair-band"),
])
def test_simulate_bad_input_is_one_line_exit_2(args, words, tmp_path, capsys):
    out = tmp_path / "x.h5"
    argv = ["simulate", "--crankshaft", PAPER, "--out", str(out), *args]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse-level errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and words in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_simulate_cutoff_below_the_first_flexible_mode_is_refused(tmp_path, capsys):
    # A cutoff under the first flexible mode leaves the reduction no mode to keep and the
    # Rayleigh fit no anchor: one line naming the field and that mode, as `modes` computes it.
    assert main(["modes", "--crankshaft", PAPER, "--count", "1", "--json"]) == 0
    first_hz = json.loads(capsys.readouterr().out)["modes"][0]["frequency_hz"]
    out = tmp_path / "x.h5"
    code = main(["simulate", "--crankshaft", PAPER, "--rpm", "1500", "--cutoff-hz", f"{0.9 * first_hz}",
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "cutoff_hz" in err and f"({first_hz:.1f} Hz)" in err and err.count("\n") == 1
    assert not out.exists()


def test_simulate_writes_no_run_file_of_a_diverged_response(tmp_path, capsys, monkeypatch):
    # Whatever makes a solver diverge, a run file of NaN lines must not pass for a result.
    import dataclasses

    from simulate import cli

    real = cli.run_simulate

    def diverged(*args, **kwargs):
        result, crank, eng = real(*args, **kwargs)
        lines = dict(result.half_orders, axial=np.full_like(result.half_orders["axial"], np.nan))
        return dataclasses.replace(result, half_orders=lines), crank, eng

    monkeypatch.setattr(cli, "run_simulate", diverged)
    out = tmp_path / "x.h5"
    assert main(["simulate", "--crankshaft", PAPER, "--rpm", "1500", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "diverged (non-finite axial lines)" in err and err.count("\n") == 1 and not out.exists()


def test_simulate_without_engine_file(tmp_path, capsys):
    text = Path(PAPER).read_text().replace('engine = "../engines/paper_engine.toml"', "")
    path = tmp_path / "noengine.toml"
    path.write_text(text)
    assert main(["simulate", "--crankshaft", str(path), "--rpm", "1500", "--out", str(tmp_path / "r.h5")]) == 2
    assert "--engine" in capsys.readouterr().err


def test_foreign_hdf5_is_refused(tmp_path):
    path = tmp_path / "foreign.h5"
    with h5py.File(path, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(InputError, match="not a crankcrack run file"):
        read_run(path)
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5 at all")
    with pytest.raises(InputError, match="not a readable HDF5 file"):
        read_run(junk)


def test_crack_sweep_json_is_monotone(capsys):
    assert main(["crack-sweep", "--crankshaft", SINGLE, "--crack-element", "5", "--depths", "0:0.6:0.05", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = out["rows"]
    assert [r["depth_ratio"] for r in rows] == pytest.approx(np.arange(13) * 0.05)
    freqs = np.array([r["frequencies_hz"] for r in rows])
    assert freqs.shape == (13, 4)
    assert np.all(np.diff(freqs, axis=0) < 0)  # the Fig. 6 analogue: all four fall with depth


def test_crack_sweep_bad_depths(capsys):
    assert main(["crack-sweep", "--crankshaft", SINGLE, "--crack-element", "5", "--depths", "0:2:0.5"]) == 2
    assert "must be in [0, 0.6]" in capsys.readouterr().err
    assert main(["crack-sweep", "--crankshaft", SINGLE, "--crack-element", "6", "--depths", "0:0.2:0.1"]) == 2
    assert "a pin element" in capsys.readouterr().err
    assert main(["crack-sweep", "--crankshaft", SINGLE, "--crack-element", "5", "--depths", "a:b"]) == 2
    assert "--depths" in capsys.readouterr().err
    for grid in ("0:0.6:1e-9", ",".join(["0.1"] * 1001)):  # 600 million modal analyses, or a thousand and one
        assert main(["crack-sweep", "--crankshaft", SINGLE, "--crack-element", "5", "--depths", grid]) == 2
        err = capsys.readouterr().err
        assert "depths; at most 1,000" in err and err.count("\n") == 1


def test_modes_with_open_crack(capsys):
    # physics.md T4.6 (prototype: 196.4 Hz at a_r = 0.4) is physics.md's element, §3.3 tractions.
    assert main(["modes", "--crankshaft", PAPER, "--supports", "free", "--crack", "16:0.4", "--json", "--count", "4",
                 "--crack-model", "linearized"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_dof"] == 456 and out["n_nodes"] == 76
    assert out["modes"][0]["frequency_hz"] == pytest.approx(196.4, abs=0.06)


def test_modes_closed_element_intact_keeps_the_mid_node_and_closed_is_uncracked(capsys):
    def modes(*extra):
        assert main(["modes", "--crankshaft", PAPER, "--supports", "free", "--json", "--count", "6", *extra]) == 0
        return json.loads(capsys.readouterr().out)

    base = modes()
    closed = modes("--crack", "16:0.0", "--closed-element", "intact")
    opened = modes("--crack", "16:0.4", "--closed-element", "intact")
    assert closed["n_dof"] == base["n_dof"] == 462  # the web keeps its 3-node element
    # A depth-0 crack is the uncracked crankshaft: the same frequencies to solver precision.
    for a, b in zip(closed["modes"], base["modes"]):
        assert a["frequency_hz"] == pytest.approx(b["frequency_hz"], rel=1e-9)
    # Held open at 0.4, statically the paper's element: the first (bending) mode falls as the
    # paper form's does (196.4 Hz above) to within the two forms' mass difference.
    assert opened["modes"][0]["frequency_hz"] == pytest.approx(196.4, rel=5e-3)
    assert opened["modes"][0]["frequency_hz"] < base["modes"][0]["frequency_hz"]


def test_simulate_checks_its_out_file_before_the_run(tmp_path, capsys, monkeypatch):
    import simulate.cli as cli

    monkeypatch.setattr(cli, "run_simulate", lambda *a, **k: pytest.fail("simulated before checking --out"))
    (tmp_path / "run.h5").mkdir()
    for out in (tmp_path / "missing" / "r.h5", tmp_path / "run.h5"):
        assert main(["simulate", "--crankshaft", PAPER, "--rpm", "1500", "--out", str(out)]) == 2
        assert capsys.readouterr().err.count("\n") == 1
