"""Report notebooks (learn/report.py, notebooks/): committed clean, executed headless on smoke data."""

import dataclasses
import json
import pathlib

import nbformat
import pytest

from learn.ensemble import make_ensemble
from learn.evaluate import evaluate
from learn.train import train
from learn.report import NOTEBOOKS, SPECTRA_DEPTHS, execute_report, physics_commands, spectra_run_name
from simulate.cli import main
from simulate.errors import InputError

from .conftest import TINY


def executed_cells(path):
    nb = nbformat.read(str(path), as_version=4)
    return [c for c in nb.cells if c.cell_type == "code"]


@pytest.mark.parametrize("kind", sorted(NOTEBOOKS))
def test_committed_notebooks_carry_no_outputs_and_a_parameters_cell(kind):
    nb = nbformat.read(str(NOTEBOOKS[kind]), as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.outputs == [] and c.execution_count is None for c in code)
    assert "parameters" in code[0].metadata.get("tags", [])


def test_physics_commands_cover_every_run_the_notebook_reads(tmp_path):
    outs = {str(a[a.index("--out") + 1]) for a, _ in physics_commands(tmp_path) if "--out" in a}
    for harmonics, model in (("40", "default"), ("all", "default"), ("40", "linearized")):
        for d in SPECTRA_DEPTHS:
            assert str(tmp_path / spectra_run_name(harmonics, d, model)) in outs
    stdout_files = {p.name for _, p in physics_commands(tmp_path) if p is not None}
    assert stdout_files == {"table3.json", "fig6_default.json", "fig6_paper.json"}


@pytest.mark.slow
def test_physics_report_executes_on_smoke_data(learnable, tmp_path):
    html = tmp_path / "physics_report.html"
    assert main(["report", "physics", "--inputs", str(tmp_path / "physics"), "--dataset", str(learnable),
                 "--out", str(html), "--quiet"]) == 0
    assert html.stat().st_size > 100_000  # figures are embedded
    cells = executed_cells(tmp_path / "physics_report.ipynb")
    assert all(o.output_type != "error" for c in cells for o in c.outputs)
    images = sum("image/png" in o.get("data", {}) for c in cells for o in c.outputs)
    assert images >= 6  # Table 3, stiffness, Fig. 6, Figs. 10–13, R_c (a) and (b)
    table3 = json.loads((tmp_path / "physics" / "table3.json").read_text())
    assert table3["paper_table3"]["plane_sequence"] == table3["paper_table3"]["paper_plane_sequence"]


@pytest.fixture(scope="module")
def evaluated(tiny_run, learnable, tmp_path_factory):
    out = tmp_path_factory.mktemp("eval")
    evaluate(tiny_run[0] / "model.pt", learnable, out, resamples=10, progress=False)
    return tiny_run[0] / "model.pt", out


def test_model_report_executes_on_smoke_data(evaluated, tmp_path, capsys):
    model, eval_dir = evaluated
    (tmp_path / "reports").mkdir()  # an output file goes into a folder that exists (simulate/atomic.py)
    html = tmp_path / "reports" / "model_report.html"
    assert main(["report", "model", "--model", str(model), "--eval", str(eval_dir), "--out", str(html), "--quiet"]) == 0
    assert str(html.resolve()) in capsys.readouterr().out
    cells = executed_cells(html.with_suffix(".ipynb"))
    assert all(o.output_type != "error" for c in cells for o in c.outputs)
    text = html.read_text()
    for figure in ("roc_by_depth.png", "pod.png", "depth_parity.png", "location_confusion.png", "reliability.png",
                   "metrics_by_speed.png", "Missed cracks", "False alarms", "gradient_boosting"):
        assert figure in text


def test_model_report_executes_on_an_ensemble(tiny_run, learnable, tmp_path, capsys):
    other = tmp_path / "other"
    train(learnable, other, dataclasses.replace(TINY, epochs=5, init_seed=4), progress=False)
    make_ensemble([tiny_run[0], other], tmp_path / "ens", progress=False)
    evaluate(tmp_path / "ens" / "model.pt", learnable, tmp_path / "eval", resamples=10, progress=False)
    html = tmp_path / "ens_report.html"
    assert main(["report", "model", "--model", str(tmp_path / "ens" / "model.pt"), "--eval", str(tmp_path / "eval"),
                 "--out", str(html), "--quiet"]) == 0
    cells = executed_cells(html.with_suffix(".ipynb"))
    assert all(o.output_type != "error" for c in cells for o in c.outputs)
    text = html.read_text()
    assert "An ensemble of 2 runs" in text and str(other.resolve()) in text and "gradient_boosting" in text


def test_a_report_of_one_model_beside_another_models_evaluation_is_refused(evaluated, learnable, tmp_path, capsys):
    # metrics.json records the checkpoint it scored: a page must not show one model's training
    # beside another's figures.
    model, eval_dir = evaluated
    assert json.loads((eval_dir / "metrics.json").read_text())["scored_model"]["file"] == str(model.resolve())
    other = tmp_path / "other"
    train(learnable, other, dataclasses.replace(TINY, epochs=2, init_seed=5), progress=False)
    html = tmp_path / "r.html"
    assert main(["report", "model", "--model", str(other / "model.pt"), "--eval", str(eval_dir), "--out", str(html),
                 "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "its metrics are of another model" in err and "\n" not in err and not html.exists()


def test_a_failing_cell_is_one_error_naming_the_cell_and_leaves_no_html(tmp_path):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("x = 1", metadata={"tags": ["parameters"]}),
                nbformat.v4.new_code_cell("raise ValueError(f'bad value {x}')")]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    path = tmp_path / "broken.ipynb"
    nbformat.write(nb, str(path))
    html = tmp_path / "broken.html"
    html.write_text("an old report")
    out = tmp_path / "out" / "broken.html"  # beside its own executed notebook, not the input
    out.parent.mkdir()
    with pytest.raises(InputError, match=r"broken.ipynb: the cell `raise ValueError\(f'bad value \{x\}'\)` failed — ValueError: bad value 7"):
        execute_report(str(path), {"x": 7}, out, progress=False)
    assert not out.exists() and (out.parent / "broken.ipynb").is_file()  # the traceback the error names
    assert [p.name for p in out.parent.iterdir()] == ["broken.ipynb"]


def test_an_interrupted_report_leaves_no_half_run_notebook(tmp_path, monkeypatch):
    import papermill

    def interrupted(source, output, **kwargs):
        pathlib.Path(output).write_text("{half of a notebook")
        raise KeyboardInterrupt

    monkeypatch.setattr(papermill, "execute_notebook", interrupted)
    with pytest.raises(KeyboardInterrupt):
        execute_report("model", {}, tmp_path / "r.html", progress=False)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, message", [
    (["report", "model", "--out", "r.html"], "--model is required"),
    (["report", "model", "--model", "missing.pt", "--eval", ".", "--out", "r.html"], "--model missing.pt: no such file"),
    (["report", "physics", "--reuse-inputs", "--inputs", "INPUTS", "--dataset", "nope.h5", "--out", "r.html"],
     "--dataset nope.h5: no such file"),
    (["report", "physics", "--notebook", "nothere.ipynb", "--reuse-inputs", "--inputs", "INPUTS", "--out", "r.html"],
     "notebook nothere.ipynb: not found"),
    (["report", "physics", "--notebook", "INPUTS/table3.json", "--reuse-inputs", "--inputs", "INPUTS", "--out", "r.html"],
     "notebook INPUTS/table3.json: not a readable Jupyter notebook"),
    (["report", "physics", "--inputs", "INPUTS", "--out", "missing/r.html"],  # refused before the physics runs
     "--out missing/r.html: folder missing does not exist"),
])
def test_report_bad_input_is_one_line_exit_2(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "INPUTS").mkdir()
    (tmp_path / "INPUTS" / "table3.json").write_text("{}")  # --reuse-inputs: no runs needed
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
