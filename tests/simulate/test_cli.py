"""`crankcrack modes` as a user runs it: JSON contract, the Table 3 comparison, one-line errors."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from simulate.cli import main

ROOT = Path(__file__).resolve().parents[2]
PAPER = str(ROOT / "data" / "crankshafts" / "paper_4cyl.toml")


def run_json(capsys, *args):
    assert main(["modes", "--crankshaft", PAPER, "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_contract_free(capsys):
    out = run_json(capsys, "--supports", "free", "--count", "8")
    assert (out["n_nodes"], out["n_elements"], out["n_dof"]) == (77, 38, 462)
    assert out["rigid_body_modes"] == 6
    assert [m["order"] for m in out["modes"]] == list(range(1, 9))
    for m in out["modes"]:
        assert set(m) == {"order", "frequency_hz", "plane", "kind"}
        assert m["plane"] in ("I", "O") and m["kind"] in ("bending", "torsion", "axial")
    assert "".join(m["plane"] for m in out["modes"]) == "IOOIOIOI"


def test_json_bearings_has_two_rigid_modes(capsys):
    out = run_json(capsys, "--supports", "bearings")
    assert out["rigid_body_modes"] == 2 and len(out["modes"]) == 10


def test_a_fine_refinement_is_solved_sparse_and_converges(capsys):
    # --refine 40: 18,246 dof, whose dense matrices (2.7 GB each) the sparse eigensolution never
    # forms; the first eight frequencies stay within the 0.5% of test_modal's convergence check.
    coarse = run_json(capsys, "--supports", "free", "--count", "8")
    fine = run_json(capsys, "--supports", "free", "--count", "8", "--refine", "40")
    assert fine["n_dof"] == 6 * (2 * 38 * 40 + 1) and fine["rigid_body_modes"] == 6
    for a, b in zip(coarse["modes"], fine["modes"]):
        assert (a["plane"], a["kind"]) == (b["plane"], b["kind"])
        assert b["frequency_hz"] == pytest.approx(a["frequency_hz"], rel=5e-3)


def test_more_modes_than_the_model_has(capsys):
    assert main(["modes", "--crankshaft", PAPER, "--json", "--count", "1000"]) == 0  # dense: all 460, and a note
    captured = capsys.readouterr()
    assert len(json.loads(captured.out)["modes"]) == 460
    assert "only 460 elastic modes (1000 asked for)" in captured.err
    assert main(["modes", "--crankshaft", PAPER, "--count", "5000", "--refine", "5"]) == 2  # sparse: refused
    err = capsys.readouterr().err.strip()
    assert "--count 5000" in err and "at most 2277 elastic modes" in err and "\n" not in err


def test_compare_paper_figures(capsys):
    out = run_json(capsys, "--supports", "free", "--compare-paper")
    table = out["paper_table3"]
    assert table["plane_sequence"] == table["paper_plane_sequence"] == "IOOIOIOI"
    assert table["mean_abs_error_pct"] <= 10.0
    errors = {r["order"]: abs(r["error_pct"]) for r in table["rows"]}
    assert all(errors[k] < 6.0 for k in (3, 6, 7, 8))
    assert table["rows"][1]["experimental_hz"] is None  # the paper has no 2nd experimental mode


def test_readable_table_with_paper_columns(capsys):
    assert main(["modes", "--crankshaft", PAPER, "--supports", "free", "--compare-paper"]) == 0
    text = capsys.readouterr().out
    assert "38 elements, 77 nodes, 462 dof" in text
    assert "254.37" in text and "1088.40" in text and "267.0" in text
    assert "plane sequence, modes 1-8: crankcrack IOOIOIOI, paper IOOIOIOI" in text


def test_bad_option_values_are_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["modes", "--crankshaft", PAPER, "--count", "zero"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--count" in err
    with pytest.raises(SystemExit):
        main(["modes", "--crankshaft", PAPER, "--supports", "springs"])
    assert "--supports" in capsys.readouterr().err
    assert main(["modes", "--crankshaft", PAPER, "--refine", "100000"]) == 2  # 45 million dof: refused, not begun
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--refine 100000: at most 1000" in err


def test_bearings_requested_on_a_shaft_without_bearings(capsys):
    single = str(ROOT / "data" / "crankshafts" / "single_cylinder.toml")
    assert main(["modes", "--crankshaft", single, "--supports", "bearings"]) == 2
    assert "defines no bearings" in capsys.readouterr().err
    assert main(["modes", "--crankshaft", single, "--json"]) == 0  # default: free when none
    assert json.loads(capsys.readouterr().out)["rigid_body_modes"] == 6


def test_console_script_runs_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(Path(PAPER).read_text().replace("diameter_mm = 48.0", "diameter_mm = -48.0"))
    proc = subprocess.run([sys.executable, "-m", "simulate.cli", "modes", "--crankshaft", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "sections.journal.diameter_mm" in proc.stderr
    ok = subprocess.run([sys.executable, "-m", "simulate.cli", "modes", "--crankshaft", PAPER,
                         "--json", "--count", "3"], capture_output=True, text=True)
    assert ok.returncode == 0 and json.loads(ok.stdout)["n_dof"] == 462


def test_ctrl_c_is_one_line_and_exit_130(monkeypatch, capsys):
    import simulate.cli as cli

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "run_modes", interrupted)
    assert main(["modes", "--crankshaft", PAPER]) == 130
    err = capsys.readouterr().err
    assert err.startswith("crankcrack: interrupted") and err.count("\n") == 1


def test_cli_crack_model_names_are_the_crack_models():
    from simulate.cli import CRACK_MODEL_NAMES
    from simulate.crack import CRACK_MODELS

    assert set(CRACK_MODEL_NAMES) == set(CRACK_MODELS)


def test_every_subcommand_prints_its_help(capsys):
    # argparse formats help strings with %: a literal "95%" in one of them made `--help` a traceback.
    import argparse

    from simulate.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert len(sub.choices) >= 8
    for name, subparser in sub.choices.items():
        text = subparser.format_help()
        assert f"crankcrack {name}" in text and "--" in text, name


@pytest.mark.parametrize("args,field", [
    (["--angle-deg", "30"], "--angle-deg"),  # the default element's mode-III factor: 0° and 45° only
    (["--angle-deg", "75", "--crack-model", "linearized"], "--angle-deg"),
    (["--case", "single-cylinder", "--angle-deg", "0"], "--angle-deg"),
    (["--mesh-factor", "0"], "--mesh-factor 0: must be in [0.25, 8]"),  # was a ZeroDivisionError traceback
    (["--case", "single-cylinder", "--mesh-factor", "100"], "--mesh-factor"),
    (["--length-mm", "1e7"], "28,700,000 far-field mesh cells at --mesh-factor 1; at most 587,776"),  # hung in gmsh
    (["--width-mm", "-70"], "--width-mm -70: must be > 0"),  # refused without CalculiX too
])
def test_validate_crack_slant_angle_errors_are_one_line(capsys, args, field):
    assert main(["validate-crack", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and field in err


def test_version_is_the_installed_packages(capsys):
    import tomllib

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    declared = tomllib.loads((Path(__file__).resolve().parents[2] / "pyproject.toml").read_text())["project"]["version"]
    assert capsys.readouterr().out.strip() == f"crankcrack {declared}"
