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

``--fitted`` adds two tighter bounds, for a detector that knows the engine only up to parameters it
must fit from the same record (the generalised likelihood-ratio test of a linear Gaussian model):
the healthy lines' derivatives J with respect to those parameters are taken by finite differences
at the sample's own engine, and only the part of the crack's signature outside their span counts,
d′_⊥ = ‖(I − P_J) Δ‖ in the noise metric (Δ = cracked − twin lines, P_J the projection on J's
columns). "speed fitted": the one parameter is the true speed (the protocol's tachometer reads it
to ±0.5%, far coarser than the lines resolve). "nuisances fitted": the speed and every
engine-to-engine nuisance the protocol draws (cylinder peak pressures and angles, bearing
stiffnesses, damping, dashpots, section factors; 28 for the union protocol) — what is left of a
crack's signature that no change of the healthy engine within the protocol can mimic, to first
order. Linearised at the true engine, so still optimistic: a real detector must also find that
point, and the nuisance ranges are not used (they are wide against what one record resolves).

    OMP_NUM_THREADS=1 python benchmarks/noise_limit.py [--config data/configs/realistic_union_snr30.toml]
        [--draws 1200] [--max-depth 0.15] [--fitted] [--workers 2]
"""

import argparse
import math
from dataclasses import replace
from multiprocessing import Pool
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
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


def _healthy(config, draw, n_band) -> np.ndarray:
    """The healthy lines of a draw (its crack element held shut), (channels, n_band)."""
    healthy = replace(draw, cracked=False, depth_ratio=0.0)
    return sample_lines(config, sample_case(config, healthy), n_band)[2]


def nuisance_variants(config, draw, step: float = 1e-3) -> list:
    """The draw with one fitted parameter moved at a time, in parameter order: speed first (by
    ``step`` relative), then the nuisances the protocol draws (angles by 100·step degrees)."""
    variants = [replace(draw, rpm=draw.rpm * (1 + step))]
    if config.pressure_scatter > 0 or config.weak_probability > 0 or config.misfire_probability > 0:
        for j in range(len(draw.cylinder_peak_pressure_pa)):
            p = list(draw.cylinder_peak_pressure_pa)
            p[j] *= 1 + step
            variants.append(replace(draw, cylinder_peak_pressure_pa=tuple(p)))
    else:  # identical cylinders: one load
        variants.append(replace(draw, peak_pressure_pa=draw.peak_pressure_pa * (1 + step)))
    if config.angle_scatter_deg > 0:
        for j in range(len(draw.cylinder_peak_angle_deg)):
            a = list(draw.cylinder_peak_angle_deg)
            a[j] += 100 * step  # 0.1°
            variants.append(replace(draw, cylinder_peak_angle_deg=tuple(a)))
    if config.bearing_stiffness_tolerance > 0:
        for j in range(len(draw.bearing_stiffness_factors)):
            b = list(draw.bearing_stiffness_factors)
            b[j] *= 1 + step
            variants.append(replace(draw, bearing_stiffness_factors=tuple(b)))
    if config.damping_tolerance > 0:
        variants.append(replace(draw, damping_factor=draw.damping_factor * (1 + step)))
    if config.dashpot_tolerance > 0:
        variants.append(replace(draw, dashpot_factor=draw.dashpot_factor * (1 + step)))
    if config.section_tolerance > 0:
        for j in range(len(draw.section_factors)):
            for k in range(3):
                f = [list(row) for row in draw.section_factors]
                f[j][k] *= 1 + step
                variants.append(replace(draw, section_factors=tuple(tuple(row) for row in f)))
    return variants


def nuisance_columns(config, draw, n_band, step: float = 1e-3, lines=None, base=None) -> tuple[np.ndarray, np.ndarray]:
    """Forward-difference derivatives of a draw's lines, one column per parameter the detector
    fits (:func:`nuisance_variants`). ``lines(config, draw, n_band)`` gives the lines
    differentiated (default: the healthy ones, the crack held shut); ``base``, the draw's own
    lines if the caller has them already. Returns (base lines (channels, n_band), J
    (channels·n_band, parameters))."""
    lines = _healthy if lines is None else lines
    base = lines(config, draw, n_band) if base is None else base
    cols = [(lines(config, v, n_band) - base).ravel() / step for v in nuisance_variants(config, draw, step)]
    return base, np.array(cols).T


def projected_detectability(config, draw) -> tuple[float, float, float]:
    """(twin d′, d′ with the speed fitted, d′ with speed and every nuisance fitted)."""
    n_band = band_lines(config.half_orders, config.max_hz, draw.rpm, config.min_half_orders)
    _, cracked, twin = sample_lines(config, sample_case(config, draw), n_band)
    sigma = np.sqrt(noise_variance_per_line(twin, draw.snr_db))[:, None] * np.ones_like(twin)
    _, jac = nuisance_columns(config, draw, n_band)
    delta = ((cracked - twin) / sigma).ravel()
    jac = jac / sigma.ravel()[:, None]

    def outside(columns):  # ‖(I − P)Δ‖: least squares leaves the part no column explains
        coef, *_ = np.linalg.lstsq(columns, delta, rcond=None)
        return float(np.linalg.norm(delta - columns @ coef))

    return float(np.linalg.norm(delta)), outside(jac[:, :1]), outside(jac)


def _fitted_job(args):
    config_path, index = args
    config = load_config(config_path)
    return projected_detectability(config, draw_sample(config, index))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--config", default=str(ROOT / "data" / "configs" / "realistic_union_snr30.toml"))
    p.add_argument("--draws", type=int, default=1200, help="protocol samples drawn (the cracked shallow ones are simulated)")
    p.add_argument("--max-depth", type=float, default=0.15)
    p.add_argument("--false-alarm", type=float, default=0.01)
    p.add_argument("--fitted", action="store_true", help="also the bounds with the speed / every nuisance fitted (~30 runs a sample)")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    config = load_config(args.config)
    z = norm.ppf(1.0 - args.false_alarm)
    draws = [d for d in (draw_sample(config, i) for i in range(args.draws))
             if d.cracked and d.depth_ratio < args.max_depth]
    print(f"{Path(args.config).name}: {len(draws)} cracked samples with a/h < {args.max_depth} among the first {args.draws}")
    if args.fitted:
        return fitted_report(args, draws, z)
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


def fitted_report(args, draws, z):
    jobs = [(args.config, d.index) for d in draws]
    out = []
    with Pool(args.workers) as pool:
        for i, r in enumerate(pool.imap(_fitted_job, jobs)):
            out.append(r)
            if (i + 1) % 20 == 0:
                print(f"  {i + 1}/{len(jobs)}", flush=True)
    d = np.array(out)
    depth = np.array([x.depth_ratio for x in draws])
    print(f"POD at {100 * args.false_alarm:g}% false alarms: twin known / speed fitted / speed and nuisances fitted")
    print("  a/h band      n   median d' (twin, speed, all)   POD (twin, speed, all)")
    for lo, hi in zip(BANDS[:-1], BANDS[1:]):
        m = (depth >= lo) & (depth < hi)
        if m.any():
            med = np.median(d[m], axis=0)
            pod = norm.cdf(d[m] - z).mean(axis=0)
            print(f"  {lo:.2f}–{hi:.2f}  {m.sum():5d}   {med[0]:7.1f} {med[1]:7.1f} {med[2]:7.1f}"
                  f"        {pod[0]:6.3f} {pod[1]:6.3f} {pod[2]:6.3f}")


if __name__ == "__main__":
    main()
