"""The beam crankshaft's free–free modes against a 3D solid's, by shape, up to the dataset's band.

Why: the 6 kHz study protocol (docs/classifier.md, "A 6 kHz band") finds shallow cracks from resonances at
3–6 kHz, where the beam model was checked only against the bar (the paper's Table 3 stops at
1.1 kHz, the single-cylinder solid check at its first six modes). Here the intact crankshaft of
``--crankshaft`` is built as a solid from the beam model's own elements (``simulate.solid``:
cylinders for shafts and pins, boxes for the webs, gmsh C3D10, CalculiX), its free–free modes are
read as the rigid motion of the material around each beam node (``solid_section_modes``), and each
beam mode is paired with the solid mode of largest MAC (``simulate.validation.pair_modes_by_shape``).

Both sides are the *bare* crankshaft (``bare_crankshaft``: no pulley, flywheel or piston–rod
masses), so what differs is the members' idealisation alone: Timoshenko beams on the axes against
the solid's joints. ``--with-masses`` puts the beam model's masses on both (in the solid as rigid
point-mass clouds of the same inertia, held by the whole end face for the pulley and flywheel and
by the nodes around the pin-end node for the piston–rod masses) — the paper's Table 3 case, whose
frequencies are printed beside.

    python benchmarks/solid_modes.py [--crankshaft paper_4cyl] [--max-hz 6000] [--modes 50]
        [--mesh-factor 1] [--edge-refinement 4] [--with-masses] [--workdir benchmarks/solid_reference/modes] [--json FILE]

The solid solve is cached in ``--workdir`` (keyed by every input); ≈ 10 minutes on 2 cores for the
4-cylinder crankshaft at the default mesh (86 k nodes), seconds when cached.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
MAC_PAIRED = 0.8  # a pair this alike or more is "the same mode"; below 0.5 the solid mode has no beam partner
MAC_UNPAIRED = 0.5
STIFF = 100.0  # --stiffen's factor: near-rigid, and still well conditioned


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--crankshaft", default="paper_4cyl", help="a file of data/crankshafts/ (name without .toml)")
    p.add_argument("--max-hz", type=float, default=6000.0, help="compare the modes up to this frequency")
    p.add_argument("--modes", type=int, default=50, help="solid elastic modes to extract (must reach past --max-hz)")
    p.add_argument("--mesh-factor", type=float, default=1.0, help="solid mesh FACTOR× finer than the 10 mm far size")
    p.add_argument("--edge-refinement", type=float, default=4.0, help="grading at the re-entrant shaft–web edges")
    p.add_argument("--workdir", default=str(ROOT / "benchmarks" / "solid_reference" / "modes"))
    p.add_argument("--length-mm", type=float, default=25.0,
                   help="length that weighs the rotations against the translations in the MAC")
    p.add_argument("--with-masses", action="store_true",
                   help="the pulley, flywheel and piston–rod masses on both models (Table 3's case)")
    p.add_argument("--crack-element", type=int, default=None,
                   help="also crack this web element (bare crankshaft; the single-cylinder check's site: the "
                        "web's journal-side end, outer face, toward the pin) and compare the drops by mode")
    p.add_argument("--depth", type=float, default=0.2, help="with --crack-element: a/h of the crack")
    p.add_argument("--stiffen", default="",
                   help="probe: comma-separated section names whose beam elements get 100× their stiffness "
                        "(e.g. web_journal_side,web_pin_side: the webs within the journal's and pin's radius)")
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--json", help="also write the table as JSON")
    args = p.parse_args(argv)

    from simulate.crankshaft import load_crankshaft
    from simulate.errors import InputError
    from simulate.mesh import build_mesh
    from simulate.solid import SolidMesh, solid_crankshaft_section_modes
    from simulate.validation import bare_crankshaft, crankshaft_free_mode_shapes, pair_modes_by_shape

    path = ROOT / "data" / "crankshafts" / f"{args.crankshaft}.toml"
    if not path.exists():
        known = ", ".join(sorted(f.stem for f in path.parent.glob("*.toml")))
        print(f"solid_modes: --crankshaft {args.crankshaft!r}: no such file in data/crankshafts/ (known: {known})",
              file=sys.stderr)
        return 2
    for name, value in (("--max-hz", args.max_hz), ("--modes", args.modes), ("--mesh-factor", args.mesh_factor),
                        ("--length-mm", args.length_mm)):
        if not value > 0:
            print(f"solid_modes: {name} {value:g}: must be > 0", file=sys.stderr)
            return 2
    crank = load_crankshaft(path)
    beam_mesh = build_mesh(crank if args.with_masses else bare_crankshaft(crank))
    what = "with its masses" if args.with_masses else "bare"
    stiffen = {name: STIFF for name in args.stiffen.split(",") if name}
    unknown = sorted(set(stiffen) - {sec.name for sec in crank.sections})
    if unknown:
        print(f"solid_modes: --stiffen {', '.join(unknown)}: no such section in {path.name} "
              f"(it has {', '.join(sec.name for sec in crank.sections)})", file=sys.stderr)
        return 2
    if stiffen and args.crack_element is not None:
        print("solid_modes: --stiffen is a probe of the intact modes; leave out --crack-element", file=sys.stderr)
        return 2
    beam_hz, beam_shapes, kinds = crankshaft_free_mode_shapes(beam_mesh, 3 * args.modes, stiffen=stiffen)
    mesh = replace(SolidMesh(), edge_ratio=args.edge_refinement).refined(args.mesh_factor)
    print(f"solid_modes: {beam_mesh.crankshaft.name} ({what}), solid mesh {mesh.tag()}, {args.modes} modes "
          "(gmsh + CalculiX; cached in --workdir)…", file=sys.stderr, flush=True)
    try:
        solid = solid_crankshaft_section_modes(beam_mesh, mesh, args.modes, args.workdir, args.threads,
                                               with_masses=args.with_masses)
    except InputError as exc:
        print(f"solid_modes: {exc}", file=sys.stderr)
        return 2
    if solid.frequencies_hz[-1] < args.max_hz:
        print(f"solid_modes: --modes {args.modes}: the solid's last mode is {solid.frequencies_hz[-1]:.0f} Hz, "
              f"below --max-hz {args.max_hz:g}; ask for more", file=sys.stderr)
        return 2
    rows, mac = pair_modes_by_shape(beam_hz, beam_shapes, solid.frequencies_hz, solid.motions,
                                    args.length_mm * 1e-3)
    misfit = np.median(solid.misfit, axis=1)

    if stiffen:
        what += f", beam sections {', '.join(stiffen)} ×{STIFF:g} stiff (a probe)"
    print(f"{beam_mesh.crankshaft.name}, {what}, free–free; solid {solid.n_nodes} nodes ({mesh.tag()}); "
          f"MAC on the {beam_mesh.coordinates_m.shape[0]} beam nodes, rotations × {args.length_mm:g} mm")
    print(" beam  kind         beam Hz | solid  solid Hz  beam/solid−1   MAC  (next)  solid misfit")
    shown = [r for r in rows if r["beam_hz"] <= args.max_hz]
    for r, kind in zip(shown, kinds):
        print(f" {r['beam'] + 1:4d}  {kind:11s} {r['beam_hz']:8.0f} | {r['solid'] + 1:5d}  {r['solid_hz']:8.0f}"
              f"  {r['error_pct']:+10.1f}%   {r['mac']:.2f}  ({r['second_mac']:.2f})  {misfit[r['solid']]:.3f}")
    below = np.flatnonzero(solid.frequencies_hz <= args.max_hz)
    best = mac.max(axis=0)
    alone = [int(j) for j in below if best[j] < MAC_UNPAIRED]
    print(f"solid modes ≤ {args.max_hz:g} Hz with no beam mode of MAC ≥ {MAC_UNPAIRED}: "
          + (", ".join(f"{j + 1} ({solid.frequencies_hz[j]:.0f} Hz, best MAC {best[j]:.2f}, misfit {misfit[j]:.3f})"
                       for j in alone) or "none"))
    bands = []
    edges = [0.0, 3000.0, args.max_hz] if args.max_hz > 3000.0 else [0.0, args.max_hz]
    for lo, hi in zip(edges[:-1], edges[1:]):
        # a pair belongs to its beam mode's band (its solid partner may lie across the edge)
        paired = [r for r in shown if lo < r["beam_hz"] <= hi and r["mac"] >= MAC_PAIRED]
        n_solid = int(np.sum((solid.frequencies_hz > lo) & (solid.frequencies_hz <= hi)))
        n_beam = int(np.sum((beam_hz > lo) & (beam_hz <= hi)))
        err = [abs(r["error_pct"]) for r in paired]
        bands.append({"band_hz": [lo, hi], "beam_modes": n_beam, "solid_modes": n_solid,
                      "paired_mac_ge_0.8": len(paired),
                      "median_abs_error_pct": float(np.median(err)) if err else None,
                      "max_abs_error_pct": float(np.max(err)) if err else None})
        print(f"{lo:5.0f}–{hi:5.0f} Hz: {n_beam} beam modes, {n_solid} solid modes, {len(paired)} beam modes "
              f"paired at MAC ≥ {MAC_PAIRED}" + (f", |beam/solid − 1| median {np.median(err):.1f}%, "
                                               f"max {np.max(err):.1f}%" if err else ""))
    table3 = None
    if args.with_masses and args.crankshaft == "paper_4cyl":
        from simulate.paper import TABLE3

        table3 = [{"order": t.order, "paper_hz": t.current_hz, "beam_hz": float(beam_hz[t.order - 1]),
                   "solid_hz": float(solid.frequencies_hz[t.order - 1])} for t in TABLE3]
        print("Table 3 (paper, current) against both, by order: "
              + "; ".join(f"{t['order']}: {t['paper_hz']:.0f} / beam {t['beam_hz']:.0f} / solid {t['solid_hz']:.0f}"
                          for t in table3))
        for name in ("beam", "solid"):
            err = [abs(t[f"{name}_hz"] / t["paper_hz"] - 1) * 100 for t in table3]
            print(f"  mean |{name}/paper − 1| over modes 1–8: {np.mean(err):.1f}%")
    drops = None
    if args.crack_element is not None:
        if args.with_masses:
            print("solid_modes: --crack-element compares the bare crankshaft; leave out --with-masses", file=sys.stderr)
            return 2
        try:
            drops = crack_drops(beam_mesh, args)
        except InputError as exc:
            print(f"solid_modes: {exc}", file=sys.stderr)
            return 2
    if args.json:
        out = {"crankshaft": beam_mesh.crankshaft.name, "bare": not args.with_masses, "table3": table3,
               "crack_drops": drops, "solid_nodes": solid.n_nodes,
               "solid_mesh": mesh.tag(), "length_mm": args.length_mm, "max_hz": args.max_hz,
               "pairs": [dict(r, kind=k) for r, k in zip(shown, kinds)],
               "solid_hz": solid.frequencies_hz.tolist(), "solid_best_mac": best.tolist(),
               "solid_misfit_median": misfit.tolist(), "unpaired_solid_modes": [j + 1 for j in alone],
               "bands": bands}
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


def crack_drops(beam_mesh, args) -> dict:
    """Frequency drop of each paired mode, beam (crack open) against solid (slot, same mesh).

    The beam is paired with the slotted solid's own intact twin (its mesh is finer at the slot
    than the uncracked solve's, so mode numbers need not agree between the two)."""
    from simulate.cli import SINGLE_CYLINDER_MOUTH_OFFSET_M
    from simulate.crack import CALIBRATED
    from simulate.solid import SolidMesh, solid_crankshaft_cracked_section_modes
    from simulate.validation import (crankshaft_free_mode_shapes, modal_assurance, pair_modes_by_shape,
                                     single_cylinder_crack_site)

    # closed_element "intact": the shipped protocols' crack model, which keeps the web's mid node
    options = replace(CALIBRATED, closed_element="intact")
    site = single_cylinder_crack_site(beam_mesh, args.depth, options, element=args.crack_element)
    mesh = replace(SolidMesh(), edge_ratio=args.edge_refinement).refined(args.mesh_factor)
    print(f"solid_modes: slot a/h {args.depth:g} in web element {args.crack_element}, cracked and intact on one "
          "mesh (gmsh + CalculiX; cached in --workdir)…", file=sys.stderr, flush=True)
    cracked, intact = solid_crankshaft_cracked_section_modes(beam_mesh, site, args.depth, mesh, args.modes,
                                                             SINGLE_CYLINDER_MOUTH_OFFSET_M, args.workdir,
                                                             args.threads)
    length = args.length_mm * 1e-3
    b0_hz, b0, _ = crankshaft_free_mode_shapes(beam_mesh, 3 * args.modes)
    b1_hz, b1, _ = crankshaft_free_mode_shapes(beam_mesh, 3 * args.modes, site)
    beam_track = modal_assurance(b0, b1, length)  # intact beam mode → the cracked one most like it
    intact_rows, _ = pair_modes_by_shape(b0_hz, b0, intact.frequencies_hz, intact.motions, length)
    # each intact solid mode → the slotted one most like it (the same nodes, so the same mode by shape)
    solid_pairs, _ = pair_modes_by_shape(intact.frequencies_hz, intact.motions, cracked.frequencies_hz,
                                         cracked.motions, length)
    rows = []
    print(f"slot a/h {args.depth:g}, web element {args.crack_element} (solid {cracked.n_nodes} nodes): "
          "frequency drop by mode, beam (crack open) and solid")
    print(" beam  beam Hz  solid Hz   MAC | beam drop  solid drop  ratio")
    for r in intact_rows:
        if r["beam_hz"] > args.max_hz or r["mac"] < MAC_PAIRED:
            continue
        j = int(np.argmax(beam_track[r["beam"]]))
        beam_drop = 100.0 * (1.0 - b1_hz[j] / b0_hz[r["beam"]])
        sc = solid_pairs[r["solid"]]
        solid_drop = 100.0 * (1.0 - sc["solid_hz"] / sc["beam_hz"])
        ratio = beam_drop / solid_drop if abs(solid_drop) > 1e-3 else float("nan")
        rows.append({"beam": r["beam"] + 1, "beam_hz": r["beam_hz"], "solid_hz": r["solid_hz"], "mac": r["mac"],
                     "beam_drop_pct": beam_drop, "solid_drop_pct": solid_drop, "ratio": ratio,
                     "beam_track_mac": float(beam_track[r["beam"], j]), "solid_track_mac": sc["mac"]})
        print(f" {r['beam'] + 1:4d}  {r['beam_hz']:7.0f}  {r['solid_hz']:8.0f}  {r['mac']:.2f} | {beam_drop:8.3f}%"
              f"  {solid_drop:9.3f}%  {ratio:5.2f}")
    return {"element": args.crack_element, "depth_ratio": args.depth, "solid_nodes": cracked.n_nodes, "rows": rows}


if __name__ == "__main__":
    sys.exit(main())
