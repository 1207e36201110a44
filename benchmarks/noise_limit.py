"""How far measurement noise alone limits crack detection (issue 7's a90/95 target): the twin oracle.

For each cracked sample of a protocol this simulates the engine as `crankcrack generate` does and
keeps both spectra the generator has: the cracked one and its healthy twin (the same engine, every
nuisance the same, the crack held shut). A detector that knew the twin exactly would face only the
measurement noise, complex Gaussian of variance p per line and component (simulate.generate.add_noise).
For two known amplitude vectors in such noise (Gaussian approximation of the Rice law, good where a
line stands above its noise) the best test at a false-alarm rate α detects with probability
Φ(d′ − z_α), d′² = Σ_k (A_cracked,k − A_twin,k)² / p over every channel and line carried. No real
detector knows the twin (it sees another engine's nuisances), so this POD is an upper bound: where
it is far above a model's, noise is not what stops the model — the engine-to-engine variation is.

    OMP_NUM_THREADS=1 python benchmarks/noise_limit.py [--config data/configs/realistic_union_snr30.toml]
        [--draws 1200] [--max-depth 0.15]
"""

import argparse
import math
from pathlib import Path

import numpy as np
from scipy.stats import norm

from simulate.generate import noise_variance_per_line, sample_lines
from simulate.protocol import band_lines, draw_sample, load_config, sample_case

ROOT = Path(__file__).resolve().parents[1]
BANDS = (0.02, 0.05, 0.08, 0.10, 0.15)


def twin_detectability(config, draw) -> float:
    """d′ of one cracked sample against its own healthy twin, at the sample's SNR."""
    n_band = band_lines(config.half_orders, config.max_hz, draw.rpm, config.min_half_orders)
    _, cracked, twin = sample_lines(config, sample_case(config, draw), n_band)
    per_line = noise_variance_per_line(twin, draw.snr_db)  # (channels,), as the generator adds it
    return math.sqrt(float(np.sum((cracked - twin) ** 2 / per_line[:, None])))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--config", default=str(ROOT / "data" / "configs" / "realistic_union_snr30.toml"))
    p.add_argument("--draws", type=int, default=1200, help="protocol samples drawn (the cracked shallow ones are simulated)")
    p.add_argument("--max-depth", type=float, default=0.15)
    p.add_argument("--false-alarm", type=float, default=0.01)
    args = p.parse_args()
    config = load_config(args.config)
    z = norm.ppf(1.0 - args.false_alarm)
    draws = [d for d in (draw_sample(config, i) for i in range(args.draws))
             if d.cracked and d.depth_ratio < args.max_depth]
    print(f"{Path(args.config).name}: {len(draws)} cracked samples with a/h < {args.max_depth} among the first {args.draws}")
    depth, dprime, web = [], [], []
    for i, d in enumerate(draws):
        depth.append(d.depth_ratio)
        web.append(d.element)
        dprime.append(twin_detectability(config, d))
        if (i + 1) % 50 == 0:
            print(f"  {i + 1}/{len(draws)}", flush=True)
    depth, dprime, web = np.array(depth), np.array(dprime), np.array(web)
    print(f"twin oracle at {100 * args.false_alarm:g}% false alarms (noise only; every nuisance known):")
    print("  a/h band      n   median d'   oracle POD")
    for lo, hi in zip(BANDS[:-1], BANDS[1:]):
        m = (depth >= lo) & (depth < hi)
        if m.any():
            pod = norm.cdf(dprime[m] - z).mean()
            print(f"  {lo:.2f}–{hi:.2f}  {m.sum():5d}  {np.median(dprime[m]):9.1f}   {pod:9.3f}")
    print("  by web (all depths drawn): web  n  median d'  oracle POD")
    for element in np.unique(web):
        m = web == element
        print(f"    {element:3d}  {m.sum():4d}  {np.median(dprime[m]):9.1f}  {norm.cdf(dprime[m] - z).mean():9.3f}")


if __name__ == "__main__":
    main()
