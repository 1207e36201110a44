"""The ``crankcrack`` console program: one subcommand per job.

Each subcommand has a ``run_*`` function that returns plain data (what the tests check) and a
printer for people; ``--json`` prints the data instead. Bad input of any kind ends in one line on
stderr, ``crankcrack: error: …``, and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from .atomic import output_file, save_figure
from .errors import InputError, SolverError
from .sections import SHEAR_COEFFICIENTS

PROG = "crankcrack"
# The names of simulate.crack.CRACK_MODELS (kept here so --help does not import scipy).
CRACK_MODEL_NAMES = ("default", "exact", "restrained", "linearized", "paper")
CRACK_MODEL_HELP = ("crack flexibility: 'exact' = the strip model with exact torsion/shear tractions on the "
                    "crack (issue 4; the default until 2026-12-18), 'restrained' = exact + the crack's own "
                    "plane-strain strip compliance + the 3D restraint of the strips' antisymmetric rotation, "
                    "'default' = restrained + the torsion compliance of 3D solid bars (ν = 0.3, web "
                    "width/thickness 1–4, a/h ≤ 0.6), 'linearized' = physics.md §3.3 mouth tractions, "
                    "'paper' = §3.3 with the paper-literal options D6, D7, D10")
CLOSED_ELEMENT_HELP = ("how the cracked web enters the mesh: 'paper' = the paper's 2-node element (D11: EB mass, "
                       "no rotary inertia, mid node dropped), 'intact' = the web's own 3-node element plus the "
                       "crack's stiffness change, so a closed crack is exactly the uncracked crankshaft "
                       "(not with --crack-model paper, whose shear-free C0 would make the open web indefinite)")


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (the default prints the whole usage block first)."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parsed(text: str, cast, what: str):
    """``cast(text)`` or an argparse error naming what was expected."""
    try:
        value = cast(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
    return value


def _positive_int(text: str) -> int:
    value = _parsed(text, int, "an integer")
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be ≥ 1")
    return value


def _resamples(text: str) -> int:
    value = _positive_int(text)
    if value > 100_000:  # 200 take ~10 minutes on a 5,000-simulation test set: 10⁸ would run for years
        raise argparse.ArgumentTypeError(f"{value} must be ≤ 100000")
    return value


def _nonnegative_int(text: str) -> int:
    value = _parsed(text, int, "an integer")
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} must be ≥ 0")
    return value


# ----------------------------------------------------------------------------- modes


def parse_crack(text: str, crack_model: str = "default", closed_element: str | None = None):
    """``ELEMENT:DEPTH`` (e.g. ``16:0.2``) → Crack; one-line InputError naming --crack."""
    from .assembly import Crack
    from .crack import crack_model_options

    element, sep, depth = text.partition(":")
    try:
        if not sep:
            raise ValueError
        number, ratio = int(element), float(depth)
    except ValueError:
        raise InputError(f"--crack {text!r}: expected ELEMENT:DEPTH_RATIO, e.g. 16:0.2") from None
    if not np.isfinite(ratio):
        raise InputError(f"--crack {text!r}: depth ratio must be a finite number")
    return Crack(number, ratio, crack_model_options(crack_model, closed_element))


def _supports_for(crank, supports: str | None, path) -> str:
    if supports is None:
        return "bearings" if crank.bearings else "free"
    if supports == "bearings" and not crank.bearings:
        raise InputError(f"--supports bearings: {path} defines no bearings (use --supports free)")
    return supports


def _open_crack_model(mesh, supports, crack):
    """The model with its crack held open (the modal view of a cracked shaft, physics.md T4.6)."""
    import dataclasses

    from .assembly import assemble

    model = assemble(mesh, supports, crack)
    if crack is None:
        return model
    return dataclasses.replace(model, stiffness=model.stiffness_open)


MAX_REFINE = 1000


def run_modes(crankshaft: str | Path, supports: str | None = None, count: int = 10,
              refine: int = 1, compare_paper: bool = False, crack=None) -> dict:
    """Modal analysis of a crankshaft file; returns the ``--json`` object of ``crankcrack modes``.

    With ``crack`` (a :class:`~simulate.assembly.Crack`) the crack is held open.
    """
    from .crankshaft import load_crankshaft
    from .mesh import build_mesh
    from .modal import SPARSE_ABOVE_DOF, modal_analysis

    crank = load_crankshaft(crankshaft)
    supports = _supports_for(crank, supports, crankshaft)
    if refine > MAX_REFINE:
        raise InputError(f"--refine {refine}: at most {MAX_REFINE} (--refine 500 is 228,006 dof, 12 s and 0.6 GB; "
                         "memory and time grow with R)")
    if crack is not None and refine != 1:
        raise InputError("--crack and --refine: element numbers refer to the unrefined mesh; "
                         "use one or the other")
    mesh = build_mesh(crank, refine)
    model = _open_crack_model(mesh, supports, crack)
    if model.n_dof > SPARSE_ABOVE_DOF and count + 8 >= model.n_dof:
        raise InputError(f"--count {count}: a model of {model.n_dof} dof (above {SPARSE_ABOVE_DOF}, so solved sparse) "
                         f"gives at most {model.n_dof - 9} elastic modes")
    result = modal_analysis(model, count)
    out = {
        "crankshaft": crank.name,
        "supports": supports,
        "n_nodes": int(model.dofs.nodes.size),
        "n_elements": mesh.n_elements,
        "n_dof": model.n_dof,
        "rigid_body_modes": result.rigid_body_modes,
        "modes": [{"order": m.order, "frequency_hz": m.frequency_hz, "plane": m.plane,
                   "kind": m.kind} for m in result.modes],
    }
    if crack is not None:
        out["crack"] = {"element": crack.element, "depth_ratio": crack.depth_ratio, "state": "open"}
    if compare_paper:
        out["paper_table3"] = _compare_table3(out["modes"])
    return out


def _pct(value: float, reference: float | None) -> float | None:
    return None if reference is None else 100.0 * (value - reference) / reference


def _compare_table3(modes: list[dict]) -> dict:
    from .paper import TABLE3

    rows = []
    for ref in TABLE3:
        mine = modes[ref.order - 1] if ref.order <= len(modes) else None
        f = mine["frequency_hz"] if mine else None
        rows.append({
            "order": ref.order,
            "frequency_hz": f,
            "plane": mine["plane"] if mine else None,
            "paper_hz": ref.current_hz,
            "paper_plane": ref.current_plane,
            "error_pct": _pct(f, ref.current_hz) if f is not None else None,
            "experimental_hz": ref.experimental_hz,
            "experimental_plane": ref.experimental_plane,
            "experimental_error_pct": _pct(f, ref.experimental_hz) if f is not None else None,
        })
    errors = [abs(r["error_pct"]) for r in rows if r["error_pct"] is not None]
    return {
        "rows": rows,
        "mean_abs_error_pct": sum(errors) / len(errors) if errors else None,
        "plane_sequence": "".join(r["plane"] or "-" for r in rows),
        "paper_plane_sequence": "".join(r["paper_plane"] for r in rows),
    }


def _print_modes(out: dict) -> None:
    crack = out.get("crack")
    crack_text = f"; crack in element {crack['element']} at depth {crack['depth_ratio']:g} (open)" if crack else ""
    print(f"{out['crankshaft']}: {out['n_elements']} elements, {out['n_nodes']} nodes, "
          f"{out['n_dof']} dof; supports: {out['supports']}; "
          f"rigid-body modes: {out['rigid_body_modes']}{crack_text}")
    table = out.get("paper_table3")
    if table is None:
        print(f"{'order':>5}  {'frequency_hz':>12}  plane  kind")
        for m in out["modes"]:
            print(f"{m['order']:>5}  {m['frequency_hz']:>12.2f}  {m['plane']:<5}  {m['kind']}")
        return
    by_order = {r["order"]: r for r in table["rows"]}
    print(f"{'order':>5}  {'crankcrack (Hz)':>22}  {'paper Table 3':>15}  {'error':>8}  "
          f"{'experiment':>12}  {'error':>8}")
    for m in out["modes"]:
        line = f"{m['order']:>5}  {m['frequency_hz']:>10.2f} {m['plane']} {m['kind']:<9}"
        r = by_order.get(m["order"])
        if r:
            line += f"  {r['paper_hz']:>11.2f} {r['paper_plane']}  {r['error_pct']:>+7.1f}%"
            if r["experimental_hz"] is not None:
                line += (f"  {r['experimental_hz']:>10.1f} {r['experimental_plane']}"
                         f"  {r['experimental_error_pct']:>+7.1f}%")
            else:
                line += f"  {'—':>12}  {'':>8}"
        print(line)
    print(f"mean |error| against the paper's current results, modes 1-8: "
          f"{table['mean_abs_error_pct']:.2f}%")
    print(f"plane sequence, modes 1-8: crankcrack {table['plane_sequence']}, "
          f"paper {table['paper_plane_sequence']}")
    if out["supports"] != "free":
        print("note: the paper's Table 3 matches the free-free model (physics.md D23); "
              "compare with --supports free")


def _cmd_modes(args) -> int:
    crack = parse_crack(args.crack, args.crack_model, args.closed_element) if args.crack else None
    out = run_modes(args.crankshaft, args.supports, args.count, args.refine, args.compare_paper, crack)
    if args.json:
        print(json.dumps(out))
    else:
        _print_modes(out)
    if len(out["modes"]) < args.count:  # stderr, so that --json stays one object
        print(f"note: the model has only {len(out['modes'])} elastic modes ({args.count} asked for)", file=sys.stderr)
    return 0


# ----------------------------------------------------------------------------- crack-sweep


MAX_DEPTHS = 1000  # each depth is a modal analysis (crack-sweep) or a solid FE run (validate-crack)


def parse_depths(text: str) -> list[float]:
    """``START:STOP:STEP`` (STOP included) or a comma list ``0,0.1,0.2``; at most MAX_DEPTHS."""
    try:
        if ":" in text:
            start, stop, step = (float(x) for x in text.split(":"))
            if not step > 0 or stop < start:
                raise ValueError
            n = int(np.floor((stop - start) / step + 1e-9))
            if n + 1 > MAX_DEPTHS:  # before the list is built: 0:0.6:1e-9 would be 600 million depths
                raise InputError(f"--depths {text!r}: {n + 1:,} depths; at most {MAX_DEPTHS:,} (each one is a "
                                 "modal analysis or a solid FE run)")
            values = [start + i * step for i in range(n + 1)]
        else:
            values = [float(x) for x in text.split(",") if x.strip()]
    except InputError:
        raise
    except ValueError:
        raise InputError(f"--depths {text!r}: expected START:STOP:STEP (e.g. 0:0.6:0.05) or a "
                         "comma list") from None
    if not values or not all(np.isfinite(values)):
        raise InputError(f"--depths {text!r}: no finite depths")
    if len(values) > MAX_DEPTHS:
        raise InputError(f"--depths: {len(values):,} depths; at most {MAX_DEPTHS:,}")
    return [round(v, 12) for v in values]


def run_crack_sweep(crankshaft: str | Path, element: int, depths: list[float], count: int = 4,
                    supports: str | None = None, crack_model: str = "default",
                    closed_element: str | None = None) -> dict:
    """First ``count`` natural frequencies against crack depth, crack held open (paper Fig. 6)."""
    from .assembly import Crack, locate_crack
    from .crack import crack_model_options
    from .crankshaft import load_crankshaft
    from .mesh import build_mesh
    from .modal import modal_analysis

    crank = load_crankshaft(crankshaft)
    supports = _supports_for(crank, supports, crankshaft)
    mesh = build_mesh(crank)
    options = crack_model_options(crack_model, closed_element)
    for depth in depths:  # validate every depth before the first solve
        locate_crack(mesh, Crack(element, depth, options))
    rows = []
    for depth in depths:
        model = _open_crack_model(mesh, supports, Crack(element, depth, options))
        modes = modal_analysis(model, count).modes
        rows.append({"depth_ratio": depth, "frequencies_hz": [m.frequency_hz for m in modes],
                     "planes": [m.plane for m in modes], "kinds": [m.kind for m in modes]})
    return {"crankshaft": crank.name, "crack_element": element, "supports": supports, "rows": rows}


def _plot_sweep(out: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    depth = [r["depth_ratio"] for r in out["rows"]]
    freqs = np.array([r["frequencies_hz"] for r in out["rows"]])
    fig, ax = plt.subplots(figsize=(6, 4))
    for i in range(freqs.shape[1]):
        ax.plot(depth, freqs[:, i], "o-", ms=3, label=f"mode {i + 1}")
    ax.set_xlabel("relative crack depth a/h")
    ax.set_ylabel("natural frequency (Hz)")
    ax.set_title(f"{out['crankshaft']}: crack in element {out['crack_element']} (open)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def _check_plot(path: str | None) -> None:
    """--plot FILE: its folder exists and matplotlib writes its suffix — checked before the work."""
    if path is None:
        return
    from matplotlib.backend_bases import FigureCanvasBase

    target = output_file(path, "--plot")
    formats = FigureCanvasBase.get_supported_filetypes()
    if target.suffix.lstrip(".").lower() not in formats:
        raise InputError(f"--plot {path}: a figure file ends in one of {', '.join('.' + f for f in sorted(formats))}")


def _cmd_crack_sweep(args) -> int:
    _check_plot(args.plot)
    out = run_crack_sweep(args.crankshaft, args.crack_element, parse_depths(args.depths),
                          args.count, args.supports, args.crack_model, args.closed_element)
    if args.plot:
        _plot_sweep(out, args.plot)
    if args.json:
        print(json.dumps({"rows": [{"depth_ratio": r["depth_ratio"],
                                    "frequencies_hz": r["frequencies_hz"]} for r in out["rows"]],
                          "crankshaft": out["crankshaft"], "crack_element": out["crack_element"],
                          "supports": out["supports"]}))
        return 0
    print(f"{out['crankshaft']}: crack in element {out['crack_element']} held open; "
          f"supports: {out['supports']}")
    n = len(out["rows"][0]["frequencies_hz"])
    print(f"{'depth':>6}  " + "  ".join(f"{'f' + str(i + 1) + ' (Hz)':>10}" for i in range(n)))
    for r in out["rows"]:
        print(f"{r['depth_ratio']:>6.3f}  " + "  ".join(f"{f:>10.2f}" for f in r["frequencies_hz"]))
    if args.plot:
        print(f"plot written to {args.plot}")
    return 0


# ----------------------------------------------------------------------------- simulate


def run_simulate(crankshaft: str | Path, rpm: float, crack=None, harmonics: int | None = 40,
                 cycles: int = 16, engine: str | Path | None = None, time_step_s: float | None = None,
                 discard: int | None = None, peak_pressure_mpa: float | None = None,
                 band_half_orders: int = 240, progress: bool = False, solver: str = "fast",
                 cutoff_hz: float | None = None, pair_band: float | None = None):
    """One breathing-crack simulation from files; returns (result, crankshaft, engine).

    ``solver="fast"`` (simulate.fast: exact propagation in a reduced basis, runs until steady;
    ``time_step_s`` is its switch-detection grid, default 10 µs, ``cutoff_hz`` the highest
    closed-state mode kept, default 20 kHz, ``pair_band`` its switch-pair probe, default 0.05 of
    max|g|, 0 off) or ``"reference"`` (HHT-α on the full model,
    ``cycles`` cycles at ``time_step_s``, default 5 µs).
    """
    from .crankshaft import load_crankshaft
    from .engine import load_engine
    from .loads import OperatingPoint
    from .simulation import SolverSettings, run_simulation

    crank = load_crankshaft(crankshaft)
    engine_path = Path(engine) if engine else crank.engine_path
    if engine_path is None:
        raise InputError(f"--engine: {crankshaft} names no engine file; pass --engine PATH")
    eng = load_engine(engine_path)
    if not (np.isfinite(rpm) and rpm > 0):
        raise InputError(f"--rpm {rpm:g}: must be > 0")
    if peak_pressure_mpa is not None and not (np.isfinite(peak_pressure_mpa) and peak_pressure_mpa > 0):
        raise InputError(f"--peak-pressure {peak_pressure_mpa:g}: must be > 0 MPa")
    if solver not in ("fast", "reference"):
        raise InputError(f"--solver {solver}: must be 'fast' or 'reference'")
    if cutoff_hz is not None and solver != "fast":
        raise InputError("--cutoff-hz: only the fast solver reduces the model (--solver fast)")
    if cutoff_hz is not None and not (np.isfinite(cutoff_hz) and cutoff_hz > 0):
        raise InputError(f"--cutoff-hz {cutoff_hz:g}: must be > 0 Hz")
    if pair_band is not None and solver != "fast":
        raise InputError("--pair-band: only the fast solver locates switches on a grid (--solver fast)")
    if pair_band is not None and not (np.isfinite(pair_band) and 0.0 <= pair_band <= 1.0):
        raise InputError(f"--pair-band {pair_band:g}: must lie in [0, 1] (a fraction of max|g|; 0: off)")
    if harmonics is not None and harmonics > band_half_orders:
        raise InputError(f"--harmonics {harmonics}: must be ≤ the {band_half_orders} half-orders of the band "
                         "('all' loads them all)")
    if discard is None:
        discard = min(6, cycles - 2)
    settings = SolverSettings(max_time_step_s=time_step_s or 5e-6, cycles=cycles, discard_cycles=discard)
    point = OperatingPoint(float(rpm), None if peak_pressure_mpa is None else peak_pressure_mpa * 1e6,
                           harmonics, band_half_orders)
    if solver == "fast":
        from dataclasses import replace

        from .fast import FastSettings, run_fast

        fast = FastSettings()
        if time_step_s is not None:
            fast = replace(fast, check_step_s=time_step_s)
        if cutoff_hz is not None:
            fast = replace(fast, cutoff_hz=cutoff_hz)
        if pair_band is not None:
            fast = replace(fast, pair_band_relative=pair_band)
        return run_fast(crank, eng, point, crack, settings, fast), crank, eng
    bar = callback = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=None, unit="step", unit_scale=True, desc="simulate", file=sys.stderr,
                   delay=2.0, leave=True)

        def advance(done, total):
            if bar.total != total:
                bar.total = total
            bar.update(done - bar.n)  # tqdm redraws at most every mininterval

        callback = advance
    try:
        result = run_simulation(crank, eng, point, crack, settings, callback)
    finally:
        if bar is not None:
            bar.close()
    return result, crank, eng


def simulate_summary(result) -> dict:
    """The ``--json`` object of ``crankcrack simulate``."""
    from .spectra import CHANNELS, top_lines

    return {
        "channels": {c: {"crack_index": result.crack_index[c],
                         "top_lines": top_lines(result.half_orders[c], result.point.speed_rpm, 10),
                         "steady_state_error": result.steady_state_error[c]} for c in CHANNELS},
        "steady_state": result.steady,
        "switches": int(result.switch_times_s.size),
        "time_step_s": result.time_step_s,
        "cycles_analysed": 1 if result.solver == "fast" else result.settings.analysed_cycles,
        "cycles_simulated": result.cycles_simulated or result.settings.cycles,
        "solver": result.solver,
        "ritz_vectors": int(result.reduced_size) if result.solver == "fast" else None,
    }


def _plot_spectra(result, path: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .spectra import CHANNEL_UNITS, ROTATING_CHANNELS

    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    excited = result.point.n_harmonics * result.half_order_hz
    for ax, channel in zip(axes.ravel(), ROTATING_CHANNELS):
        # The half-order lines the crack index is made of (for the fast solver these are exact line
        # integrals; an FFT of its sparser signal samples would alias the >100 kHz ringing).
        amp = result.half_orders[channel][1:]
        f = np.arange(1, amp.size + 1) * result.half_order_hz
        ax.semilogy(f, np.maximum(amp, 1e-12), lw=0.6, marker=".", ms=2)
        ax.axvline(excited, color="tab:red", lw=0.8, ls="--", label=f"excitation band ({excited:.0f} Hz)")
        ax.set_title(f"{channel}  (R_c = {result.crack_index[channel]:.3g})")
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel(f"amplitude ({CHANNEL_UNITS[channel]})")
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def _cmd_simulate(args) -> int:
    output_file(args.out)  # before the run (the reference's takes minutes at low speed), as --plot
    _check_plot(args.plot)
    crack = parse_crack(args.crack, args.crack_model, args.closed_element) if args.crack else None
    harmonics = None if args.harmonics == "all" else int(args.harmonics)
    result, crank, eng = run_simulate(args.crankshaft, args.rpm, crack, harmonics, args.cycles,
                                      args.engine, args.time_step, args.discard,
                                      args.peak_pressure, progress=True, solver=args.solver,
                                      cutoff_hz=args.cutoff_hz, pair_band=args.pair_band)
    from .runfile import write_run

    diverged = [c for c, a in result.half_orders.items() if not np.all(np.isfinite(a))]
    if diverged:  # never a run file of NaN lines that looks like a result
        raise SolverError(f"the response diverged (non-finite {diverged[0]} lines); nothing written to {args.out}")
    engine_file = Path(args.engine) if args.engine else crank.engine_path
    # The input files themselves, verbatim: with the attributes they make the run reproducible.
    write_run(args.out, result, crank.name, eng.name,
              {"crankshaft_toml": Path(args.crankshaft).read_text(encoding="utf-8"),
               "engine_toml": engine_file.read_text(encoding="utf-8")})
    title = (f"{crank.name}, {args.rpm:g} rpm, "
             + (f"crack {crack.element}:{crack.depth_ratio:g}" if crack else "no crack"))
    if args.plot:
        _plot_spectra(result, args.plot, title)
    summary = simulate_summary(result)
    if args.json:
        print(json.dumps(summary))
        return 0
    print(title)
    if result.solver == "fast":
        print(f"fast solver: {summary['cycles_simulated']} cycles ({result.reduced_size} Ritz vectors), "
              f"the last analysed with exact line integrals; {summary['switches']} crack switches; "
              f"steady state: {'yes' if result.steady else 'NO'}")
    else:
        print(f"{result.settings.cycles} cycles at Δt = {result.time_step_s * 1e6:.3f} µs, last "
              f"{result.settings.analysed_cycles} analysed; {summary['switches']} crack switches; "
              f"steady state: {'yes' if result.steady else 'NO'}")
    print(f"{'channel':<16} {'R_c':>10}  largest half-order lines (k: amplitude)")
    for c, ch in summary["channels"].items():
        lines = ", ".join(f"{t['k']}: {t['amplitude']:.3g}" for t in ch["top_lines"][:4])
        print(f"{c:<16} {ch['crack_index']:>10.4g}  {lines}")
    print(f"written: {args.out}" + (f", {args.plot}" if args.plot else ""))
    return 0


def _harmonics(text: str) -> str:
    if text == "all":
        return text
    value = _parsed(text, int, "a number of half-orders or 'all'")
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value}: must be ≥ 1")
    return text


def _float(text: str) -> float:
    value = _parsed(text, float, "a number")
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


# ----------------------------------------------------------------------------- validate-crack


# The single-cylinder solid's grading at its re-entrant shaft–web edges: 4× finer there meets the
# 0.5% convergence target (docs/validation.md, "The crack element against 3D solids").
DEFAULT_EDGE_REFINEMENT = 4.0


def run_validate_crack(case: str = "bar", depths=(0.1, 0.2, 0.3, 0.4), mesh_factor: float = 1.0,
                       workdir: str | Path = "runs/validate-crack", crack_model: str = "default",
                       progress: bool = False, width_mm: float = 70.0, thickness_mm: float = 41.0,
                       length_mm: float = 400.0, edge_refinement: float = DEFAULT_EDGE_REFINEMENT,
                       angle_deg: float = 45.0, shear_coefficient: str = "cowper") -> dict:
    """Beam crack element against gmsh + CalculiX solids, depth by depth (``--json`` object).

    ``angle_deg`` (bar only) slants the crack plane from the cross-section: 45° is the paper's
    crack, 0° a perpendicular one (mode III from torsion with no inclined-crack factor, which
    separates the strip model's 3D error from the 45° crack's own terms). ``shear_coefficient``
    ("cowper" | "hutchinson") is the beam model's Timoshenko coefficient (``rectangle_section``)."""
    from dataclasses import replace

    from .crack import CRACK_MODELS
    from .solid import SolidMesh, require_tools, solid_bar_modes
    from .validation import BarCase, bar_beam_modes, compare_rows, first_of_each_kind

    depths = sorted({0.0, *depths})
    for d in depths:
        if not 0.0 <= d <= 0.6:
            raise InputError(f"--depths: {d:g} must be in [0, 0.6] for the solid check")
    if not 1.0 <= edge_refinement <= 16.0:
        raise InputError(f"--edge-refinement {edge_refinement:g}: must be in [1, 16]")
    if not 0.25 <= mesh_factor <= 8.0:  # 8: a mesh 8× finer has ~500× the bar's nodes (hours, GBs)
        raise InputError(f"--mesh-factor {mesh_factor:g}: must be in [0.25, 8]")
    if shear_coefficient not in SHEAR_COEFFICIENTS:
        raise InputError(f"--shear-coefficient {shear_coefficient!r}: expected one of {', '.join(SHEAR_COEFFICIENTS)}")
    if angle_deg != 45.0 and case != "bar":
        raise InputError(f"--angle-deg {angle_deg:g}: only the bar case takes another slant angle")
    options = CRACK_MODELS[crack_model]
    if angle_deg != options.angle_deg:
        if options.tractions == "exact" and angle_deg not in (0.0, 45.0):
            raise InputError(f"--angle-deg {angle_deg:g}: the {crack_model} crack element takes 0 or 45 "
                             "(its inclined-crack mode-III factor is tabulated for those); "
                             "--crack-model linearized takes any angle in [0, 60]")
        if not 0.0 <= angle_deg <= 60.0:
            raise InputError(f"--angle-deg {angle_deg:g}: must be in [0, 60]")
        options = replace(options, angle_deg=angle_deg)
    if case == "single-cylinder":
        require_tools()
        return _validate_single_cylinder(depths, mesh_factor, workdir, crack_model, progress, edge_refinement,
                                         shear_coefficient)
    for name, value in (("--width-mm", width_mm), ("--thickness-mm", thickness_mm), ("--length-mm", length_mm)):
        if not value > 0:
            raise InputError(f"{name} {value:g}: must be > 0")
    if length_mm < 4 * max(width_mm, thickness_mm):
        raise InputError(f"--length-mm {length_mm:g}: must be at least 4× the larger section side "
                         "(a beam model is compared)")
    bar = BarCase(length_mm * 1e-3, width_mm * 1e-3, thickness_mm * 1e-3)
    mesh = SolidMesh().refined(mesh_factor)
    # The mesh sizes are absolute (mm), so a long or wide bar is a mesh of its volume: at most that
    # of the default bar at the finest --mesh-factor (a 10 km bar hung in gmsh).
    cells = bar.length_m * bar.width_m * bar.thickness_m / mesh.size_m ** 3
    largest = 0.400 * 0.070 * 0.041 / SolidMesh().refined(8.0).size_m ** 3
    if cells > largest:
        raise InputError(f"--length-mm × --width-mm × --thickness-mm: {cells:,.0f} far-field mesh cells at --mesh-factor "
                         f"{mesh_factor:g}; at most {largest:,.0f} (the 400 × 70 × 41 mm bar at --mesh-factor 8)")
    require_tools()  # after the checks that need no solver, so a bad bar is refused anywhere
    beam, solid, nodes = {}, {}, {}
    for d in depths:
        beam[d] = first_of_each_kind(*bar_beam_modes(bar, d, options, shear_coefficient=shear_coefficient))
        if progress:
            print(f"validate-crack: solid bar at depth {d:g} (gmsh + CalculiX)…", file=sys.stderr, flush=True)
        cracked, intact = solid_bar_modes(bar.length_m, bar.width_m, bar.thickness_m, d, bar.material,
                                          mesh, workdir=Path(workdir), angle_deg=angle_deg)
        solid[d] = first_of_each_kind(cracked.frequencies_hz, cracked.kinds)
        solid[(d, "intact")] = first_of_each_kind(intact.frequencies_hz, intact.kinds)
        nodes[d] = cracked.n_nodes
    rows = compare_rows(depths, beam, solid)
    return {"case": case, "crack_model": crack_model, "shear_coefficient": shear_coefficient,
            "mesh_factor": mesh_factor, "bar_mm": [length_mm, width_mm, thickness_mm], "angle_deg": angle_deg,
            "solid_nodes": {str(d): n for d, n in nodes.items()}, "rows": rows}


SINGLE_CYLINDER = Path(__file__).resolve().parents[1] / "data" / "crankshafts" / "single_cylinder.toml"
SINGLE_CYLINDER_MOUTH_OFFSET_M = 0.002  # keeps the slot's mouth off the section step at r = 25.5 mm


def _validate_single_cylinder(depths, mesh_factor, workdir, crack_model, progress, edge_refinement,
                              shear_coefficient="cowper", n_ordered=6) -> dict:
    """The paper's single-cylinder crankshaft, crack in web element 5 (paper §5.3, Fig. 6)."""
    from dataclasses import replace

    from .crack import CRACK_MODELS
    from .crankshaft import load_crankshaft
    from .mesh import build_mesh
    from .solid import SolidMesh, solid_crankshaft_modes
    from .validation import compare_rows, crankshaft_beam_modes, first_of_each_kind, single_cylinder_crack_site

    beam_mesh = build_mesh(replace(load_crankshaft(SINGLE_CYLINDER), shear_coefficient=shear_coefficient))
    options = CRACK_MODELS[crack_model]
    solid_mesh = SolidMesh(edge_ratio=edge_refinement).refined(mesh_factor)
    beam, solid, nodes, ordered = {}, {}, {}, {}
    for d in depths:
        site = single_cylinder_crack_site(beam_mesh, d, options)
        bf, bk = crankshaft_beam_modes(beam_mesh, site)
        beam[d] = first_of_each_kind(bf, bk)
        if progress:
            print(f"validate-crack: solid single-cylinder crankshaft at depth {d:g} (gmsh + CalculiX)…",
                  file=sys.stderr, flush=True)
        cracked, intact = solid_crankshaft_modes(beam_mesh, site, d, solid_mesh,
                                                 SINGLE_CYLINDER_MOUTH_OFFSET_M, workdir=Path(workdir))
        solid[d] = first_of_each_kind(cracked.frequencies_hz, cracked.kinds)
        solid[(d, "intact")] = first_of_each_kind(intact.frequencies_hz, intact.kinds)
        nodes[d] = cracked.n_nodes
        ordered[d] = (bf, bk, cracked, intact)
    rows = compare_rows(depths, beam, solid)
    b0 = ordered[0.0][0]
    for row in rows:  # the first modes by order too: the crankshaft's modes mix kinds
        bf, bk, cracked, intact = ordered[row["depth_ratio"]]
        row["modes_by_order"] = [
            {"order": i + 1, "beam_kind": bk[i], "solid_kind": cracked.kinds[i], "beam_hz": float(bf[i]),
             "solid_hz": float(cracked.frequencies_hz[i]),
             "error_pct": 100.0 * (bf[i] / cracked.frequencies_hz[i] - 1.0),
             "beam_drop_pct": 100.0 * (1.0 - bf[i] / b0[i]),
             "solid_drop_pct": 100.0 * (1.0 - cracked.frequencies_hz[i] / intact.frequencies_hz[i])}
            for i in range(min(n_ordered, bf.size, cracked.frequencies_hz.size))]
    return {"case": "single-cylinder", "crack_model": crack_model, "shear_coefficient": shear_coefficient,
            "mesh_factor": mesh_factor,
            "edge_refinement": edge_refinement,
            "crack": {"element": 5, "cracked_end": "i", "mouth": "outer face", "lean": "toward the pin",
                      "mouth_offset_mm": SINGLE_CYLINDER_MOUTH_OFFSET_M * 1e3},
            "solid_nodes": {str(d): n for d, n in nodes.items()}, "rows": rows}


def _plot_validation(out: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kinds = [m["kind"] for m in out["rows"][0]["modes"]]
    fig, axes = plt.subplots(1, len(kinds), figsize=(3.2 * len(kinds), 3.4))
    for ax, kind in zip(np.atleast_1d(axes), kinds):
        d = [r["depth_ratio"] for r in out["rows"]]
        get = lambda key: [next(m[key] for m in r["modes"] if m["kind"] == kind) for r in out["rows"]]  # noqa: E731
        ax.plot(d, get("solid_drop_pct"), "ko-", ms=4, label="solid (CalculiX)")
        ax.plot(d, get("beam_drop_pct"), "s--", ms=4, label="beam crack element")
        ax.set_title(kind)
        ax.set_xlabel("a/h")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("frequency drop (%)")
    np.atleast_1d(axes)[0].legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def _cmd_validate_crack(args) -> int:
    _check_plot(args.plot)
    out = run_validate_crack(args.case, parse_depths(args.depths), args.mesh_factor, args.workdir,
                             args.crack_model, progress=not args.json, width_mm=args.width_mm,
                             thickness_mm=args.thickness_mm, length_mm=args.length_mm,
                             edge_refinement=args.edge_refinement, angle_deg=args.angle_deg,
                             shear_coefficient=args.shear_coefficient)
    if args.plot:
        _plot_validation(out, args.plot)
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"crack element vs solid ({out['case']}, crack model {out['crack_model']}, shear coefficient "
          f"{out['shear_coefficient']}, mesh factor {out['mesh_factor']:g})")
    print(f"{'a/h':>5}  {'mode':<11} {'beam Hz':>9} {'solid Hz':>9} {'error':>7} {'beam drop':>10} "
          f"{'solid drop':>10} {'ratio':>6}")
    for r in out["rows"]:
        for m in r["modes"]:
            ratio = m["beam_drop_pct"] / m["solid_drop_pct"] if abs(m["solid_drop_pct"]) > 1e-9 else float("nan")
            print(f"{r['depth_ratio']:>5.2f}  {m['kind']:<11} {m['beam_hz']:>9.1f} {m['solid_hz']:>9.1f} "
                  f"{m['error_pct']:>+6.2f}% {m['beam_drop_pct']:>9.2f}% {m['solid_drop_pct']:>9.2f}% "
                  f"{ratio:>6.2f}")
    return 0


# ----------------------------------------------------------------------------- entry point


# ----------------------------------------------------------------------------- generate


def _cmd_generate(args) -> int:
    from .generate import generate
    from .protocol import load_config

    config = load_config(args.config)
    if args.samples is not None:  # the first N samples of the protocol (sample i does not depend on N)
        import dataclasses

        config = dataclasses.replace(config, samples=args.samples)
    try:
        summary = generate(config, args.out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                           store_signals=args.store_signals, progress=not args.quiet, reuse=args.reuse,
                           store_phases=args.store_phases, store_signatures=args.store_signatures)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; finished chunks are kept — rerun the same command to resume",
              file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(summary))
        return 0
    if summary["already_complete"]:
        print(f"{summary['out']}: already complete ({summary['samples']} samples of this config); nothing to do")
        return 0
    rate = summary["simulated_this_run"] / summary["seconds"] * 3600 if summary["seconds"] > 0 else float("nan")
    print(f"{summary['out']}: {summary['samples']} samples, {summary['ok']} ok, {summary['failed']} failed; "
          f"{summary['bytes_per_sample'] / 1e3:.1f} kB/sample")
    if summary["simulated_this_run"]:
        print(f"this run: {summary['simulated_this_run']} simulations in {summary['seconds']:.1f} s "
              f"({rate:,.0f} per hour)")
    for reason, count in sorted(summary["failure_reasons"].items(), key=lambda kv: -kv[1])[:5]:
        print(f"  failed ×{count}: {reason}")
    return 0


def _cmd_healthy_table(args) -> int:
    import time

    from .healthy_table import build_healthy_table, save_table
    from .protocol import load_config

    config = load_config(args.config)
    output_file(args.out)  # before the simulations
    started = time.perf_counter()
    table = build_healthy_table(config, args.rpm_step, args.pressure_step, args.workers, progress=not args.quiet)
    save_table(table, args.out)
    summary = {"out": str(args.out), "speeds": int(table.rpm.size), "pressures": int(table.pressure_mpa.size),
               "rpm": [float(table.rpm[0]), float(table.rpm[-1])],
               "pressure_mpa": [float(table.pressure_mpa[0]), float(table.pressure_mpa[-1])],
               "seconds": time.perf_counter() - started, "sha256": table.sha256}
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{args.out}: nominal healthy lines at {summary['speeds']} speeds ({summary['rpm'][0]:.0f}–"
              f"{summary['rpm'][1]:.0f} rpm) × {summary['pressures']} peak pressures ({summary['pressure_mpa'][0]:g}–"
              f"{summary['pressure_mpa'][1]:g} MPa); {summary['seconds']:.0f} s")
    return 0


def _cmd_signatures(args) -> int:
    from .protocol import load_config
    from .signatures import make_signatures

    try:
        summary = make_signatures(args.data, load_config(args.config), args.out, min_depth=args.min_depth,
                                  max_depth=args.max_depth, workers=args.workers, progress=not args.quiet)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; finished blocks are kept — rerun the same command to resume", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(summary))
    elif summary["already_complete"]:
        print(f"{summary['out']}: already complete ({summary['signatures']} signatures of {summary['data']}); nothing to do")
    elif summary["read_from_file"]:
        print(f"{summary['out']}: {summary['signatures']} crack signatures ({summary['min_depth']:g} < a/h ≤ "
              f"{summary['max_depth']:g}, every split) read from {summary['data']} (made with --store-signatures) "
              f"in {summary['seconds']:.1f} s")
    else:
        print(f"{summary['out']}: {summary['signatures']} crack signatures ({summary['min_depth']:g} < a/h ≤ "
              f"{summary['max_depth']:g}, every split) of {summary['data']}, each checked against its crack index; "
              f"{summary['simulated_this_run']} simulated in {summary['seconds']:.0f} s")
    return 0


# ----------------------------------------------------------------------------- info


def _span(values, fmt: str, unit: str = "") -> str:
    return "none" if values is None else f"{values[0]:{fmt}}–{values[1]:{fmt}}{unit}"


def _kernels(numerics: dict | None) -> str:
    if not numerics:
        return "not recorded"
    parts = [f"OpenBLAS {numerics.get('blas_core') or '?'}", f"numpy {numerics.get('numpy', '?')}"]
    if numerics.get("torch"):
        parts.append(f"torch {numerics['torch']} ({numerics.get('torch_cpu_capability', '?')})")
    return ", ".join(parts) + f", {numerics.get('machine', '?')}"


def _dataset_lines(d: dict) -> list[str]:
    state = "complete" if d["complete"] else "unfinished"
    failed = ", ".join(f"{k}: {v}" for k, v in d["failure_reasons"].items())
    stored = ", ".join(f"{k} {'yes' if v else 'no'}" for k, v in d["stored"].items())
    return [
        f"{d['path']}: crankcrack dataset (schema version {d['schema_version']}), made by crankcrack "
        f"{d['crankcrack_version']}, {state} ({d['chunks_done']}/{d['chunks']} chunks)",
        f"  samples         {d['samples']}: {d['ok']} ok ({d['cracked']} cracked, {d['healthy']} healthy), "
        f"{d['failed']} failed{f' ({failed})' if failed else ''}, {d['pending']} pending",
        f"  cracks          a/h {_span(d['depth_ratio'], '.3f')} on webs {', '.join(map(str, d['web_elements']))}",
        f"  speeds, noise   {_span(d['rpm'], '.0f', ' rpm')}; SNR {_span(d['snr_db'], '.1f', ' dB')}"
        + (f" ({d['noise_free']} noise-free)" if d["noise_free"] else ""),
        f"  lines           {len(d['channels'])} channels × {d['half_orders']} half-orders ({', '.join(d['channels'])})",
        f"  stored          {stored}",
        f"  protocol        {d['config_source']} (config sha256 {d['config_sha256']})",
        f"  dataset sha256  {d['dataset_sha256'] or 'none until complete'}",
        f"  kernels         {_kernels(d['numerics'])}",
        f"  size            {d['bytes'] / 1e6:.1f} MB ({d['bytes'] / max(d['samples'], 1) / 1e3:.1f} kB a sample)",
    ]


def _model_lines(d: dict) -> list[str]:
    runs = "one run" if d["kind"] == "model" else f"an ensemble of {d['members']} runs"
    table = d["healthy_table"]["path"] if d["healthy_table"] else "none"
    seeds = ", ".join(f"{s}" + ("" if i is None or i == s else f" (init {i})") for s, i in zip(d["seed"], d["init_seed"]))
    epochs = ", ".join(f"{b} of {e}" for b, e in zip(d["best_epoch"], d["epochs_run"]))
    return [
        f"{d['path']}: crankcrack model ({runs}), {d['parameters']:,} parameters"
        + (" a run" if d["members"] > 1 else ""),
        f"  weights sha256  {d['weights_sha256']}",
        f"  trained on      {d['dataset_path']} (dataset sha256 {d['dataset_sha256']})",
        f"  inputs          {len(d['channels'])} channels × {d['half_orders']} half-orders"
        + (f" to {d['band_max_hz']:g} Hz" if d["band_max_hz"] else "")
        + f"; phases {d['phase_inputs']}; relative levels {'yes' if d['relative_levels'] else 'no'}; healthy table {table}",
        f"  training        seed {seeds}; best epoch {epochs}; reported speeds {_span(d['training_rpm'], '.0f', ' rpm')}",
        f"  calibration     temperature {d['temperature']:.4g}, depth interval margin {d['depth_interval_margin']:.4g}",
        f"  split sha256    {d['split_sha256']}",
        f"  kernels         {_kernels(d['numerics'])}",
    ]


def _cmd_info(args) -> int:
    path = Path(args.path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    import h5py

    if h5py.is_hdf5(path):
        from .dataset import describe_dataset

        described, lines = describe_dataset(path), _dataset_lines
    else:
        from learn.train import describe_checkpoint

        try:
            described = describe_checkpoint(path)
        except InputError as exc:  # a checkpoint of another version keeps its own line
            if "not a crankcrack model checkpoint" not in str(exc):
                raise
            raise InputError(f"{path}: neither a crankcrack dataset (HDF5) nor a model checkpoint") from None
        lines = _model_lines
    if args.json:
        print(json.dumps(described))
    else:
        print("\n".join(lines(described)))
    return 0


# ----------------------------------------------------------------------------- learn: train, evaluate, diagnose


def _cmd_train(args) -> int:
    from learn.train import load_train_config, train

    cfg = load_train_config(args.config, epochs=args.epochs, seed=args.seed, init_seed=args.init_seed,
                            healthy_table=str(Path(args.healthy_table).resolve()) if args.healthy_table else None)
    summary = train(args.data, args.out, cfg, progress=not args.quiet)
    if args.json:
        print(json.dumps(summary))
    else:
        avg = summary["averaged_epochs"]
        kept = (f"weights averaged over epochs {avg['epochs'][0]}-{avg['epochs'][1]}" if avg and avg["kept"]
                else f"best epoch {summary['best_epoch']} of {summary['epochs_run']}")
        print(f"{summary['model']}: {kept}, validation loss "
              f"{summary['val_loss']:.4f}; {summary['train']}/{summary['validation']}/{summary['test']} train/validation/"
              f"test simulations; {summary['seconds']:.0f} s")
    return 0


def _cmd_ensemble(args) -> int:
    from learn.ensemble import SUMMARY_KEYS, make_ensemble

    summary = make_ensemble(args.runs, args.out, progress=not args.quiet)
    if args.json:
        print(json.dumps(summary))
        return 0
    labels = {"presence_auc_depth_ge_10pct": "AUC a/h≥10%", "pod_a90_95_pct": "a90/95 %", "depth_mae_pct": "depth MAE",
              "location_top1_depth_ge_20pct": "location≥20%", "ece": "ECE", "depth_interval_coverage_90": "coverage 90%"}
    rows = [(m["run"], m) for m in summary["members"]] + [("ensemble", summary["ensemble"])]
    width = max(len(name) for name, _ in rows)
    print(f"validation split ({summary['validation']} simulations; in-sample threshold and calibration)")
    print(f"{'run':{width}s}" + "".join(f"  {labels[k]:>12s}" for k in SUMMARY_KEYS))
    for name, m in rows:
        print(f"{name:{width}s}" + "".join(f"  {'—' if m[k] is None else format(m[k], '.4f'):>12s}" for k in SUMMARY_KEYS))
    print(f"written: {summary['model']} (evaluate and diagnose read it as one model)")
    return 0


def _cmd_evaluate(args) -> int:
    from learn.baselines import default_cache
    from learn.evaluate import evaluate

    cache = None if args.no_baseline_cache else (args.baseline_cache or default_cache())
    m = evaluate(args.model, args.data, args.out, resamples=args.resamples, progress=not args.quiet,
                 baseline_cache=cache)
    if args.json:
        print(json.dumps(m))
        return 0
    keys = ("presence_auc", "presence_auc_depth_ge_10pct", "pod_a90_95_pct", "depth_mae_pct",
            "location_top1_depth_ge_20pct", "ece", "depth_interval_coverage_90")
    print(f"{'method':<18}" + "".join(f"{k.replace('presence_', '').replace('_depth', '')[:16]:>18}" for k in keys))
    rows = {"model": m["model"], **m["baselines"]}
    deepest = 100.0 * m["test"]["deepest_crack"]

    def shown(key, value):
        if value is None:
            return "—"
        if key == "pod_a90_95_pct" and value > deepest:  # the POD fit extrapolated past every tested crack
            return f"> {deepest:.0f}"
        return format(value, ".3f")
    for name, vals in rows.items():
        print(f"{name:<18}" + "".join(f"{shown(k, vals[k]):>18}" for k in keys))
    print(f"written: {Path(args.out) / 'metrics.json'} and figures")
    return 0


def _cmd_diagnose(args) -> int:
    from learn.diagnose import diagnose

    d = diagnose(args.model, args.signal, args.rpm)
    from learn.diagnose import LINE_ENERGY_WARN, SPEED_SEARCH, SPEED_WARN

    if abs(d["rpm_of_lines"] / args.rpm - 1.0) > SPEED_WARN:
        print(f"diagnose: warning: the record's half-order lines sit at {d['rpm_of_lines']:.1f} rpm, "
              f"{100 * (d['rpm_of_lines'] / args.rpm - 1):+.2f}% from --rpm {args.rpm:g}; its lines are read "
              "there (check the tachometer)", file=sys.stderr)
    if d["line_energy_fraction"] is not None and d["line_energy_fraction"] < LINE_ENERGY_WARN:
        print(f"diagnose: warning: only {100 * d['line_energy_fraction']:.0f}% of the record's energy is on the "
              f"half-order lines of any speed within ±{100 * SPEED_SEARCH:g}% of --rpm {args.rpm:g}: "
              "is it a steady record of this engine at that speed?", file=sys.stderr)
    if d["outside_training_speeds"]:
        lo, hi = d["training_rpm_range"]
        print(f"diagnose: warning: {args.rpm:g} rpm is outside the speeds this model was trained on "
              f"({lo:.0f}–{hi:.0f} rpm): past them its depth and web are not reliable, nor is its "
              "false-alarm rate (docs/classifier.md, \"Every method past the trained speeds\")", file=sys.stderr)
    if args.json:
        print(json.dumps(d))
        return 0
    lo, hi = d["depth_interval_90"]
    print(f"crack probability {d['presence_probability']:.3f}; depth a/h {d['depth_ratio']:.3f} "
          f"(90% interval {lo:.3f}–{hi:.3f}); most likely webs: "
          + ", ".join(f"{w['element']} ({w['probability']:.2f})" for w in d["webs"]))
    return 0


def _cmd_report(args) -> int:
    from learn.report import execute_report, physics_inputs

    notebook = args.notebook or args.kind
    output_file(args.out)  # before the physics runs or the notebook
    if args.kind == "physics":
        inputs = Path(args.inputs)
        if args.dataset is not None and not Path(args.dataset).is_file():  # before ~20 s of runs
            raise InputError(f"--dataset {args.dataset}: no such file")
        if not args.reuse_inputs or not (inputs / "table3.json").is_file():
            physics_inputs(inputs, progress=not args.quiet)
        params = {"inputs_dir": inputs, "dataset": Path(args.dataset) if args.dataset else "",
                  "solid_dir": Path(args.solid)}
    else:
        for flag, value in (("--model", args.model), ("--eval", args.eval)):
            if value is None:
                raise InputError(f"report model: {flag} is required")
        model, eval_dir = Path(args.model), Path(args.eval)
        if not model.is_file():
            raise InputError(f"--model {model}: no such file (a `crankcrack train` RUN_DIR/model.pt)")
        if not (eval_dir / "metrics.json").is_file():
            raise InputError(f"--eval {eval_dir}: no metrics.json there (run `crankcrack evaluate --out {eval_dir}` first)")
        metrics = json.loads((eval_dir / "metrics.json").read_text())
        scored = metrics.get("scored_model")  # absent in evaluations made before it was recorded
        if scored is not None:
            from learn.evaluate import file_sha256

            if file_sha256(model) != scored["sha256"]:
                raise InputError(f"--eval {eval_dir}: its metrics are of another model ({scored['file']}), "
                                 f"not --model {model}")
        test = args.data or metrics["test"]["file"]
        if not Path(test).is_file():
            raise InputError(f"--data {test}: no such file (the test data that {eval_dir} scored)")
        params = {"model_path": model, "eval_dir": eval_dir, "test_data": Path(test)}
    html = execute_report(notebook, params, args.out, progress=not args.quiet)
    print(f"report: {html.resolve()}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Cracked-crankshaft vibration: physics, datasets, "
                     "crack classifier.", formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    from .runfile import package_version

    parser.add_argument("--version", action="version", version=f"{PROG} {package_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("modes", help="natural frequencies and mode shapes of a crankshaft",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--crankshaft", required=True, metavar="PATH",
                   help="crankshaft description (TOML), e.g. data/crankshafts/paper_4cyl.toml")
    p.add_argument("--supports", choices=("bearings", "free"), default=None,
                   help="main-bearing springs, or a free-free crankshaft "
                   "(default: bearings when the file defines any, else free)")
    p.add_argument("--count", type=_positive_int, default=10, metavar="N",
                   help="number of elastic modes")
    p.add_argument("--refine", type=_positive_int, default=1, metavar="R",
                   help="split every element of the file into R elements (convergence checks)")
    p.add_argument("--compare-paper", action="store_true",
                   help="add the paper's Table 3 (current and experimental results) with errors")
    p.add_argument("--crack", metavar="ELEMENT:DEPTH",
                   help="hold a crack open in a web element, e.g. 16:0.2 (depth ratio a/h)")
    p.add_argument("--crack-model", choices=tuple(CRACK_MODEL_NAMES), default="default",
                   help=CRACK_MODEL_HELP)
    p.add_argument("--closed-element", choices=("paper", "intact"), default=None,
                   help=CLOSED_ELEMENT_HELP + " (default: the crack model's, 'paper')")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(handler=_cmd_modes)

    p = sub.add_parser("crack-sweep", help="natural frequencies against crack depth (paper Fig. 6)",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--crankshaft", required=True, metavar="PATH", help="crankshaft description (TOML)")
    p.add_argument("--crack-element", required=True, type=_positive_int, metavar="E",
                   help="web element that carries the crack (paper numbering)")
    p.add_argument("--depths", default="0:0.6:0.05", metavar="START:STOP:STEP",
                   help="relative depths a/h, STOP included, or a comma list")
    p.add_argument("--count", type=_positive_int, default=4, metavar="N", help="modes per depth")
    p.add_argument("--supports", choices=("bearings", "free"), default=None,
                   help="default: bearings when the file defines any, else free")
    p.add_argument("--crack-model", choices=tuple(CRACK_MODEL_NAMES), default="default",
                   help=CRACK_MODEL_HELP)
    p.add_argument("--closed-element", choices=("paper", "intact"), default=None,
                   help=CLOSED_ELEMENT_HELP + " (default: the crack model's, 'paper')")
    p.add_argument("--plot", metavar="FILE.png", help="plot frequencies against depth")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(handler=_cmd_crack_sweep)

    p = sub.add_parser("simulate", help="breathing-crack transient of a running engine, with spectra",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--crankshaft", required=True, metavar="PATH", help="crankshaft description (TOML)")
    p.add_argument("--engine", metavar="PATH",
                   help="engine file (default: the one the crankshaft file names)")
    p.add_argument("--rpm", required=True, type=_float, help="engine speed (rev/min)")
    p.add_argument("--crack", metavar="ELEMENT:DEPTH", help="breathing crack, e.g. 16:0.2")
    p.add_argument("--crack-model", choices=tuple(CRACK_MODEL_NAMES), default="default",
                   help=CRACK_MODEL_HELP)
    p.add_argument("--closed-element", choices=("paper", "intact"), default=None,
                   help=CLOSED_ELEMENT_HELP + " (default: the crack model's, 'paper')")
    p.add_argument("--harmonics", type=_harmonics, default="40",
                   help="half-orders of the load series (the paper keeps 40), or 'all' up to the band")
    p.add_argument("--peak-pressure", type=_float, metavar="MPA",
                   help="peak cylinder pressure (default: the engine file's)")
    p.add_argument("--solver", choices=("fast", "reference"), default="fast",
                   help="fast: exact propagation in a reduced modal basis until steady (issue 5); "
                        "reference: HHT-α on the full model")
    p.add_argument("--cycles", type=_positive_int, default=16, help="engine cycles simulated (reference)")
    p.add_argument("--discard", type=int, default=None,
                   help="initial cycles discarded (reference; default: min(6, cycles − 2))")
    p.add_argument("--time-step", type=_float, default=None, metavar="S",
                   help="largest time step (reference, default 5e-6) or switch-detection grid (fast, default 1e-5, "
                        "on which --pair-band finds every switch of a crack that chatters)")
    p.add_argument("--cutoff-hz", type=_float, default=None, metavar="HZ",
                   help="fast solver: highest closed-state mode kept (default 20000; the rest enter through "
                        "static corrections). On a web whose crack chatters the worst torsion and axial "
                        "lines are up to 2.7%% off the exact solution at 20 kHz and within 1%% at 160 kHz, "
                        "14-22 times slower (benchmarks/fast_self_convergence.py)")
    p.add_argument("--pair-band", type=_float, default=None, metavar="R",
                   help="fast solver: a grid step whose ends both lie within R × max|g| of the hysteresis band "
                        "is probed for two switches inside it (default 0.05; 0: off, which misses some "
                        "switches of a crack that chatters, as the solver did before 2026-12-24)")
    p.add_argument("--out", required=True, metavar="RUN.h5", help="HDF5 file for signals and spectra")
    p.add_argument("--plot", metavar="FILE.png", help="plot the four spectra (log scale)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(handler=_cmd_simulate)

    p = sub.add_parser("validate-crack", help="crack element against 3D solid FE (gmsh + CalculiX)",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--case", choices=("bar", "single-cylinder"), default="bar",
                   help="free–free bar with a 45° slot (section by --width-mm/--thickness-mm), or the "
                        "paper's single-cylinder crankshaft with the slot in web element 5")
    p.add_argument("--depths", default="0.1:0.4:0.1", metavar="START:STOP:STEP",
                   help="relative depths a/h (0 is always added as the reference)")
    p.add_argument("--width-mm", type=_float, default=70.0, help="bar section width (along the crack front)")
    p.add_argument("--thickness-mm", type=_float, default=41.0, help="bar section thickness (crack depth direction)")
    p.add_argument("--length-mm", type=_float, default=400.0, help="bar length")
    p.add_argument("--angle-deg", type=_float, default=45.0,
                   help="bar: slant of the crack plane from the cross-section (45 = the paper's crack, "
                        "0 = perpendicular)")
    p.add_argument("--mesh-factor", type=_float, default=1.0,
                   help="divide every solid mesh size by this (convergence checks)")
    p.add_argument("--edge-refinement", type=_float, default=DEFAULT_EDGE_REFINEMENT, metavar="RATIO",
                   help="single-cylinder: mesh RATIO× finer at the re-entrant shaft–web edges "
                        "(stress singularities that slow the solid's convergence; 1 = off, as "
                        "before 2026-12-17; bars have no such edges)")
    p.add_argument("--crack-model", choices=tuple(CRACK_MODEL_NAMES), default="default",
                   help=CRACK_MODEL_HELP)
    p.add_argument("--shear-coefficient", choices=SHEAR_COEFFICIENTS, default="cowper",
                   help="the beam model's Timoshenko shear coefficient: Cowper's (physics.md D2) or "
                        "Hutchinson's aspect-dependent one (J. Appl. Mech. 2001), which puts the 70 × 41 "
                        "bar's intact bending frequencies within 0.2%% of the solid's")
    p.add_argument("--workdir", default="runs/validate-crack", help="CalculiX input/output files")
    p.add_argument("--plot", metavar="FILE.png", help="plot frequency drops against depth")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(handler=_cmd_validate_crack)

    p = sub.add_parser("generate", help="a spectral dataset from a protocol (HDF5; resumable, deterministic)",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("config", metavar="CONFIG.toml", help="dataset protocol, e.g. data/configs/realistic.toml")
    p.add_argument("--out", required=True, metavar="FILE.h5", help="dataset file (a killed run resumes into it)")
    p.add_argument("--workers", type=_positive_int, default=1, help="local worker processes")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run the simulations on a Dask distributed cluster (replaces --workers)")
    p.add_argument("--resume", action="store_true",
                   help="insist on finishing an interrupted run (rerunning the command also resumes)")
    p.add_argument("--store-signals", action="store_true", help="also keep each sample's analysed cycle")
    p.add_argument("--store-phases", action=argparse.BooleanOptionalAction, default=True,
                   help="keep the phase of every noisy line (spectra_phase; the spectra are the same bits), which "
                        "the default training config reads; --no-store-phases: amplitudes only, about half the file")
    p.add_argument("--store-signatures", action="store_true",
                   help="also keep each cracked sample's clean crack signature (crack_signature: its lines minus the "
                        "same engine's with the crack held shut, solved beside every run, so no extra simulation), "
                        "which `crankcrack signatures` then reads instead of simulating the cracks again")
    p.add_argument("--samples", type=_positive_int, metavar="N",
                   help="only the protocol's first N samples (identical to those of the full run)")
    p.add_argument("--reuse", metavar="PRIOR.h5",
                   help="copy the samples an earlier run of the same protocol holds (a complete file, e.g. a --samples "
                        "prefix, or an unfinished run's journal) instead of simulating them again; one chunk is "
                        "re-simulated and must match")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(handler=_cmd_generate)

    p = sub.add_parser("healthy-table", help="the protocol's nominal healthy lines over speed and load (a model input)",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("config", metavar="CONFIG.toml", help="dataset protocol whose nominal engine is tabulated")
    p.add_argument("--out", required=True, metavar="FILE.npz", help="the table (written atomically)")
    p.add_argument("--rpm-step", type=_float, default=0.005, help="relative speed step of the geometric grid")
    p.add_argument("--pressure-step", type=_float, default=0.25, metavar="MPA", help="peak-pressure step")
    p.add_argument("--workers", type=_positive_int, default=1, help="local worker processes")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(handler=_cmd_healthy_table)

    p = sub.add_parser("signatures", help="each cracked sample's clean crack signature, for training's signature_transplant",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("data", metavar="FILE.h5", help="a complete `crankcrack generate` file")
    p.add_argument("--config", required=True, metavar="CONFIG.toml", help="the protocol that made it (checked)")
    p.add_argument("--out", required=True, metavar="FILE.npz", help="the signatures (a killed run resumes into it)")
    p.add_argument("--max-depth", type=_float, default=0.2, help="only cracks with a/h at most this")
    p.add_argument("--min-depth", type=_float, default=0.0, help="... and above this")
    p.add_argument("--workers", type=_positive_int, default=1, help="local worker processes")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(handler=_cmd_signatures)

    p = sub.add_parser("info", help="what a dataset file or a model checkpoint holds (provenance, contents, hashes)",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("path", metavar="FILE.h5|model.pt", help="a `generate` dataset (finished or not) or a `train`/`ensemble` model")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(handler=_cmd_info)

    p = sub.add_parser("train", help="train the crack classifier on a dataset file",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--data", required=True, metavar="FILE.h5", help="a complete `crankcrack generate` file")
    p.add_argument("--out", required=True, metavar="RUN_DIR", help="folder for model.pt, split.npz, history.json")
    p.add_argument("--config", metavar="TOML", help="training settings (learn/train.py: TrainConfig)")
    p.add_argument("--epochs", type=_positive_int, help="override the config's epochs")
    p.add_argument("--seed", type=_nonnegative_int, help="override the config's seed (split, initialisation, batches)")
    p.add_argument("--init-seed", type=_nonnegative_int,
                   help="initialisation, dropout and batch order only; the split stays the seed's (ensemble members)")
    p.add_argument("--healthy-table", metavar="FILE.npz",
                   help="`crankcrack healthy-table` of the data's protocol: also feed the lines relative to it")
    p.add_argument("--quiet", action="store_true", help="no per-epoch progress on stderr")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(handler=_cmd_train)

    p = sub.add_parser("ensemble", help="several training runs on one split as one model",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("runs", nargs="+", metavar="RUN_DIR",
                   help="`crankcrack train` folders (or their model.pt): one training file and split "
                        "(e.g. --init-seed 0, 1, 2, …)")
    p.add_argument("--out", required=True, metavar="ENS_DIR", help="folder for model.pt and split.npz")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(handler=_cmd_ensemble)

    p = sub.add_parser("evaluate", help="score a model and the baselines on held-out simulations",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--model", required=True, metavar="RUN_DIR/model.pt",
                   help="a `crankcrack train` or `crankcrack ensemble` model.pt")
    p.add_argument("--data", required=True, metavar="TEST.h5",
                   help="test file (the training file itself: only its test split is scored)")
    p.add_argument("--out", required=True, metavar="EVAL_DIR", help="folder for metrics.json and figures")
    p.add_argument("--resamples", type=_resamples, default=200,
                   help="bootstrap resamples for the 95%% intervals (at most 100,000)")
    cache = p.add_mutually_exclusive_group()
    cache.add_argument("--baseline-cache", metavar="DIR", type=Path,
                       help="folder that keeps the fitted baselines, keyed by what they were fitted on, so "
                            "the next evaluation on the same training simulations skips their fit "
                            "(default: $CRANKCRACK_CACHE, else $XDG_CACHE_HOME/crankcrack, else ~/.cache/crankcrack)")
    cache.add_argument("--no-baseline-cache", action="store_true", help="fit the baselines afresh, keep nothing")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--json", action="store_true", help="print metrics.json on stdout")
    p.set_defaults(handler=_cmd_evaluate)

    p = sub.add_parser("diagnose", help="crack probability, depth and web from a measured signal",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--model", required=True, metavar="RUN_DIR/model.pt",
                   help="a `crankcrack train` or `crankcrack ensemble` model.pt")
    p.add_argument("--signal", required=True, metavar="FILE",
                   help="NPZ (one array per channel + sample_rate_hz) or CSV (time_s + one column per channel), the "
                        "channels recorded simultaneously; for a model with phase_inputs = crank_angle the record "
                        "must start at cycle angle 0 (the firing TDC of the first cylinder of the firing order)")
    p.add_argument("--rpm", required=True, type=_float, help="engine speed during the record")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=_cmd_diagnose)

    p = sub.add_parser("report", help="execute a report notebook (notebooks/) to HTML",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("kind", choices=("physics", "model"),
                   help="physics: Table 3, crack element, Fig. 6, Figs. 10–13, crack index; "
                        "model: dataset, training, evaluation, baselines, worst failures")
    p.add_argument("--out", required=True, metavar="REPORT.html", help="HTML page (the executed .ipynb goes beside it)")
    p.add_argument("--inputs", default="runs/physics", metavar="DIR",
                   help="physics: folder for the outputs of the CLI runs the report reads (made here)")
    p.add_argument("--reuse-inputs", action="store_true", help="physics: keep the runs already in --inputs")
    p.add_argument("--dataset", metavar="FILE.h5", help="physics: a realistic-protocol dataset for the crack-index scatter")
    p.add_argument("--solid", default="benchmarks/solid_reference", metavar="DIR",
                   help="physics: `validate-crack --json` outputs (solid-FE frequencies for the Fig. 6 analogue)")
    p.add_argument("--model", metavar="RUN_DIR/model.pt", help="model: the trained model")
    p.add_argument("--eval", metavar="EVAL_DIR", help="model: the folder `crankcrack evaluate` wrote")
    p.add_argument("--data", metavar="TEST.h5", help="model: the test file (default: the one EVAL_DIR scored)")
    p.add_argument("--notebook", metavar="PATH", help="another notebook with the same parameters")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(handler=_cmd_report)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except InputError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except SolverError as exc:
        print(f"{PROG}: solver failed: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # `crankcrack … | head`: the reader left; not an error of ours
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:  # Ctrl-C: every file is written whole or not at all (simulate/atomic.py)
        print(f"{PROG}: interrupted (the files it had written are whole; none is left half-written)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
