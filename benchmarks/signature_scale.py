"""How large a shallow crack's signature is, line by line — against the measurement noise and
against the engine-to-engine spread a classifier sees (issue 7 study, a90/95).

noise_limit.py says a detector that knew each engine's healthy twin would find 90% of even the
2–5% cracks at 30 dB (d′ = the signature's length in noise units over every line). This asks
what kind of signature that is: a small relative change of the strong lines (measured at a
per-line SNR far above the protocol's 30 dB, and which a learner would have to predict to that
precision), or a large change of weak lines? For each cracked draw of the protocol in the chosen
depth range it simulates the cracked lines A and the healthy twin's A_h (the same engine, no
crack: noise_limit.py's oracle), and prints

- d′ = ‖(A − A_h)/σ‖ (σ: the generator's noise per line);
- ρ₅₀: the relative change |A − A_h|/A_h such that lines changed by less carry half of d′²;
- the part of d′² on lines changed by less than 1%;
- the per-line SNR A_h/σ of the five lines carrying most of d′²;
- z₅₀ and z_max: the change of ln A in units of the spread (standard deviation) of ln A over the
  healthy engines of ``--data`` within ±``--rpm-window`` of the draw's speed (noisy records, as a
  classifier sees them; lines outside any of their bands are left out), and ‖z‖ over all lines.

    OMP_NUM_THREADS=1 python benchmarks/signature_scale.py [--config data/configs/realistic_union_intact_snr30.toml]
        [--data runs/union_intact.h5] [--draws 300] [--min-depth 0.05] [--max-depth 0.10] [--workers 2]

Result (docs/classifier.md, "Shallow cracks: a generalisation gap"; the 23 cracks of 5–10% among the first 300
draws, 15 s): median d′ 44, ρ₅₀ 25%, 0.3% of d′² on lines changed by less than 1%, the top
lines' per-line SNR 27 (5–57), z₅₀ 0.38 engine-spread standard deviations, z_max 3.0 (1.3–5.7),
‖z‖ 11 (a healthy engine's own deviation from its neighbours' mean is √lines ≈ 38–60 by
construction). A shallow crack's evidence is a change of a quarter in weak lines each measured at
about 30 dB — not a sub-percent change a learner would have to resolve — but every such line moves
by less than the engines' own spread: only the pattern across lines tells a crack.
"""

import argparse
import sys
from multiprocessing import Pool
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

from simulate.dataset import OK, open_dataset, read
from simulate.generate import noise_variance_per_line, sample_lines
from simulate.protocol import band_lines, draw_sample, load_config, sample_case

ROOT = Path(__file__).resolve().parents[1]


def signature(config_path: str, index: int):
    """(draw, cracked lines, twin lines, noise σ per channel) of one draw."""
    config = load_config(config_path)
    d = draw_sample(config, index)
    n = band_lines(config.half_orders, config.max_hz, d.rpm, config.min_half_orders)
    _, cracked, twin = sample_lines(config, sample_case(config, d), n)
    return d, cracked, twin, np.sqrt(noise_variance_per_line(twin, d.snr_db))


def _job(args):
    return signature(*args)


def share_below(values: np.ndarray, weights: np.ndarray, share: float = 0.5) -> float:
    """The value v such that the entries below v carry ``share`` of the weights' sum."""
    o = np.argsort(values)
    cum = np.cumsum(weights[o]) / weights.sum()
    return float(values[o][min(np.searchsorted(cum, share), o.size - 1)])


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--config", default=str(ROOT / "data" / "configs" / "realistic_union_intact_snr30.toml"))
    p.add_argument("--data", default=str(ROOT / "runs" / "union_intact.h5"),
                   help="a file of the protocol's engines: the healthy spread at each speed comes from its healthy records")
    p.add_argument("--draws", type=int, default=300)
    p.add_argument("--min-depth", type=float, default=0.05)
    p.add_argument("--max-depth", type=float, default=0.10)
    p.add_argument("--rpm-window", type=float, default=40.0)
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args()
    config = load_config(a.config)
    if not np.isfinite(draw_sample(config, 0).snr_db):
        raise SystemExit(f"{a.config}: draws no noise; d′ is in units of the noise")
    draws = (draw_sample(config, i) for i in range(min(a.draws, config.samples)))
    jobs = [(a.config, d.index) for d in draws if d.cracked and a.min_depth <= d.depth_ratio < a.max_depth]
    with Pool(a.workers) as pool:
        rows = pool.map(_job, jobs)
    with open_dataset(a.data) as f:
        healthy = np.flatnonzero((read(f, "meta/status") == OK) & (read(f, "labels/crack_present") == 0))
        rpm = read(f, "params/rpm_measured")[healthy]
        spectra = f["spectra"]
        print(" draw   a/h  web   rpm     d'   rho50(%)  d'^2 <1%  SNR top5   z50    zmax    |z|  healthy")
        out = []
        for d, cracked, twin, sigma in rows:
            n = cracked.shape[1]
            near = np.sort(healthy[np.abs(rpm - d.rpm) < a.rpm_window])
            if near.size < 20:
                print(f"{d.index:5d}: fewer than 20 healthy records of {a.data} within ±{a.rpm_window:g} rpm; skipped",
                      file=sys.stderr)
                continue
            spread = np.std(np.log(spectra[near][:, :, :n].astype(np.float64)), axis=0)  # NaN: a line outside some band
            delta = cracked - twin
            c = ((delta / sigma[:, None]) ** 2).ravel()
            rho = (np.abs(delta) / twin).ravel()
            z = (np.abs(np.log(cracked / twin)) / spread).ravel()
            known = np.isfinite(z)
            top = np.argsort(c)[::-1][:5]
            r = (d.index, d.depth_ratio, d.element, d.rpm, np.sqrt(c.sum()), 100 * share_below(rho, c),
                 c[rho < 0.01].sum() / c.sum(), np.median((twin / sigma[:, None]).ravel()[top]),
                 share_below(z[known], c[known]), z[known].max(), np.linalg.norm(z[known]), near.size)
            out.append(r)
            print(f"{r[0]:5d} {r[1]:.3f} {r[2]:3d} {r[3]:5.0f} {r[4]:7.1f} {r[5]:9.2f} {r[6]:9.3f} {r[7]:9.0f}"
                  f" {r[8]:6.3f} {r[9]:6.2f} {r[10]:6.1f} {r[11]:6d}")
    m = np.median(np.array([r[4:11] for r in out]), axis=0)
    print(f"{len(out)} cracked draws with {a.min_depth} ≤ a/h < {a.max_depth}; medians: d′ {m[0]:.1f}, ρ50 {m[1]:.1f}%, "
          f"share of d′² on lines changed < 1% {m[2]:.3f}, top lines' SNR {m[3]:.0f}, z50 {m[4]:.2f}, "
          f"z_max {m[5]:.2f}, ‖z‖ {m[6]:.1f}")


if __name__ == "__main__":
    main()
