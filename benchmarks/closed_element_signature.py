"""How much the crack element's closed (depth-0) form moves a healthy engine's lines (crack option
closed_element; docs/datasets.md, "Datasets").

With the paper's form (D11) the cracked web becomes a 2-node element with EB mass and no rotary
inertia, its mid node dropped, so a crankshaft with a closed crack is not the uncracked one. The
dataset protocols simulate every healthy sample with such a closed element at a drawn web ("so
the mesh is not a label"), which makes the web that holds it a hidden nuisance of every healthy
sample — and, on the cracked ones, a second cue to the crack's web besides the crack itself. The
measure is the noise-whitened distance d′² = Σ (A − A_uncracked)² / σ² over every line and channel
carried, σ² the protocol's noise per line at 30 dB (simulate.generate.noise_variance_per_line),
the scale of the twin oracle in benchmarks/noise_limit.py; beside it, a 5% crack's own signature
(cracked against its twin, same element form).

    OMP_NUM_THREADS=1 python benchmarks/closed_element_signature.py [--draws 4] [--depth 0.05]
"""

import argparse
from dataclasses import replace
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

from simulate.fast import run_fast
from simulate.generate import noise_variance_per_line, sample_lines
from simulate.protocol import band_lines, draw_sample, load_config, sample_case

ROOT = Path(__file__).resolve().parents[1]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--config", default=str(ROOT / "data" / "configs" / "realistic_union_no_nuisance.toml"))
    p.add_argument("--draws", type=int, default=4, help="operating points (the protocol's first draws)")
    p.add_argument("--depth", type=float, default=0.05)
    p.add_argument("--snr-db", type=float, default=30.0)
    a = p.parse_args()
    config = load_config(a.config)
    rows = {form: {w: [] for w in config.webs} for form in ("paper", "intact")}
    crack5 = {form: {w: [] for w in config.webs} for form in ("paper", "intact")}
    for i in range(a.draws):
        d = draw_sample(config, i)
        n = band_lines(config.half_orders, config.max_hz, d.rpm, config.min_half_orders)
        case = sample_case(config, replace(d, cracked=False, depth_ratio=0.0))
        r = run_fast(case.crankshaft, case.engine, case.point, None, case.settings, config.fast_settings)
        uncracked = np.array([r.half_orders[c][1:n + 1] for c in config.channels])
        var = noise_variance_per_line(uncracked, a.snr_db)[:, None]
        print(f"draw {i}: {d.rpm:.0f} rpm, {d.peak_pressure_pa / 1e6:.2f} MPa, {uncracked.size} lines", flush=True)
        for form in ("paper", "intact"):
            cfg = replace(config, closed_element=form)
            for w, element in enumerate(config.webs):
                draw = replace(d, cracked=True, depth_ratio=a.depth, element=element, web_index=w)
                _, cracked, twin = sample_lines(cfg, sample_case(cfg, draw), n)
                rows[form][element].append(float(np.sum((twin - uncracked) ** 2 / var)))
                crack5[form][element].append(float(np.sum((cracked - twin) ** 2 / var)))
    print(f"median over {a.draws} operating points of d′² at {a.snr_db:g} dB "
          f"(closed element vs the uncracked engine | a {100 * a.depth:g}% crack vs its twin):")
    print("  web   paper form         intact form")
    for element in config.webs:
        print(f"  {element:3d}  {np.median(rows['paper'][element]):7.0f} | {np.median(crack5['paper'][element]):6.0f}"
              f"    {np.median(rows['intact'][element]):7.0f} | {np.median(crack5['intact'][element]):6.0f}")


if __name__ == "__main__":
    main()
