"""Report notebooks: make the physics report's inputs with the CLIs, execute a notebook headless.

The two notebooks in ``notebooks/`` only *read* what the command-line programs wrote (their
first cell is a papermill ``parameters`` cell of file paths), so a report shows exactly what a
user would get from the same commands. This module

- runs the commands the physics report reads (:func:`physics_inputs`), printing each one as a
  shell line so it can be rerun by hand, into one folder;
- executes a notebook with papermill (parameters injected after the ``parameters`` cell; any cell
  error stops the run) and converts the executed notebook to a self-contained HTML page
  (nbconvert) — :func:`execute_report`.

papermill is used rather than a hand-written nbclient loop because parameter injection, per-cell
progress and the error report naming the failing cell are exactly what it does.
"""

from __future__ import annotations

import contextlib
import io
import os
import shlex
import sys
import time
from pathlib import Path

from simulate.atomic import output_file, output_folder, written_whole
from simulate.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = {"physics": ROOT / "notebooks" / "physics_report.ipynb",
             "model": ROOT / "notebooks" / "model_report.ipynb"}

# The paper's §7 setting (crack in web element 16, 1500 rpm) at the depths of its Figs. 10–13.
SPECTRA_DEPTHS = (0.0, 0.02, 0.04, 0.1, 0.2, 0.4)
PAPER_CRANKSHAFT = "data/crankshafts/paper_4cyl.toml"  # in the checkout, whatever the working folder
SINGLE_CYLINDER = "data/crankshafts/single_cylinder.toml"


def _checkout_file(path: str) -> str:
    """A checkout file as a path relative to the working folder (so printed commands rerun as shown)."""
    return os.path.relpath(ROOT / path)


def spectra_run_name(harmonics: str, depth: float, crack_model: str = "default") -> str:
    """File name of one §7 run in the physics folder, e.g. ``spectra_h40_d0.20.h5``."""
    model = "" if crack_model == "default" else f"_{crack_model}"
    return f"spectra_h{harmonics}{model}_d{depth:.2f}.h5"


def physics_commands(out_dir: Path, depths=SPECTRA_DEPTHS) -> list[tuple[list[str], Path | None]]:
    """The CLI calls behind the physics report: (argv, file that receives stdout or None)."""
    d = Path(out_dir)
    paper, single = _checkout_file(PAPER_CRANKSHAFT), _checkout_file(SINGLE_CYLINDER)
    cmds: list[tuple[list[str], Path | None]] = [
        (["modes", "--crankshaft", paper, "--supports", "free", "--count", "8", "--compare-paper",
          "--json"], d / "table3.json"),
    ]
    for model in ("default", "paper"):
        cmds.append((["crack-sweep", "--crankshaft", single, "--crack-element", "5", "--depths",
                      "0:0.6:0.05", "--count", "4", "--supports", "free", "--crack-model", model, "--json"],
                     d / f"fig6_{model}.json"))
    # The default element under both excitations, and physics.md's own element (`linearized`, the
    # one its T7.3 prototype figures were computed with) under the paper's.
    for harmonics, model in (("40", "default"), ("all", "default"), ("40", "linearized")):
        for depth in depths:
            cmds.append((["simulate", "--crankshaft", paper, "--rpm", "1500", "--crack", f"16:{depth:g}",
                          "--crack-model", model, "--harmonics", harmonics,
                          "--out", str(d / spectra_run_name(harmonics, depth, model)), "--json"], None))
    return cmds


def physics_inputs(out_dir: str | Path, depths=SPECTRA_DEPTHS, progress: bool = True) -> Path:
    """Run :func:`physics_commands` in-process (the same code as the shell commands) into ``out_dir``."""
    from simulate.cli import main

    out_dir = output_folder(out_dir, "--inputs")
    cmds = physics_commands(out_dir, depths)
    started = time.perf_counter()
    for i, (argv, stdout_file) in enumerate(cmds, 1):
        line = "crankcrack " + shlex.join(argv) + (f" > {stdout_file}" if stdout_file else "")
        if progress:
            print(f"[{i:2d}/{len(cmds)} {time.perf_counter() - started:4.0f} s] {line}", file=sys.stderr, flush=True)
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            rc = main(argv)
        if rc != 0:
            raise InputError(f"physics inputs: `{line}` failed with exit code {rc}")
        if stdout_file is not None:
            with written_whole(stdout_file) as partial:
                partial.write_text(buf.getvalue())
    return out_dir


def execute_report(kind_or_path: str, parameters: dict, html_out: str | Path, progress: bool = True) -> Path:
    """Execute a report notebook with ``parameters`` and write ``html_out`` (and the executed .ipynb beside it).

    Paths among the parameters are resolved to absolute paths, since the notebook runs in the
    checkout's root folder. A cell error raises :class:`InputError` naming the cell and the error, and leaves no HTML.
    """
    import nbformat
    import papermill
    from jupyter_client.kernelspec import NoSuchKernel
    from nbconvert import HTMLExporter

    notebook = NOTEBOOKS.get(kind_or_path, Path(kind_or_path))
    if not notebook.is_file():
        raise InputError(f"notebook {notebook}: not found (run from a crankcrack checkout, or pass --notebook)")
    try:
        nbformat.read(str(notebook), as_version=4)
    except Exception as exc:  # nbformat raises its own types, json's and OSError for a foreign file
        reason = " ".join(str(exc).split())[:120]
        raise InputError(f"notebook {notebook}: not a readable Jupyter notebook ({type(exc).__name__}: {reason})") from None
    html_out = output_file(html_out)
    executed = html_out.with_suffix(".ipynb")
    params = {k: (str(Path(v).resolve()) if isinstance(v, Path) else v) for k, v in parameters.items()}
    if html_out.exists():
        html_out.unlink()  # never leave an old report that looks like this run's
    try:
        with written_whole(executed, suffix=".ipynb") as partial:  # a Ctrl-C leaves no half-run notebook
            try:
                papermill.execute_notebook(str(notebook), str(partial), parameters=params, kernel_name="python3",
                                           cwd=str(ROOT), progress_bar=progress, log_output=False,
                                           extra_arguments=["--IPKernelApp.log_level=ERROR"])  # no TCP banner
            except papermill.PapermillExecutionError:
                os.replace(partial, executed)  # the failed run's notebook is the traceback the error names
                raise
    except NoSuchKernel:
        raise InputError("no 'python3' Jupyter kernel in this environment (pip install ipykernel)") from None
    except papermill.PapermillExecutionError as e:
        first = next((line for line in e.source.splitlines() if line.strip() and not line.startswith("#")), "")
        message = e.evalue.splitlines()[0] if e.evalue else ""
        raise InputError(f"{notebook.name}: the cell `{first[:60]}` failed — {e.ename}: {message} "
                         f"(traceback in {executed})") from None
    body, _ = HTMLExporter(exclude_input_prompt=True, exclude_output_prompt=True).from_notebook_node(
        nbformat.read(str(executed), as_version=4))
    with written_whole(html_out) as partial:
        partial.write_text(body, encoding="utf-8")
    return html_out
