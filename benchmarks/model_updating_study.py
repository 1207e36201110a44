"""Can a detector find an engine's own parameters from one record? (issue 7 study; a prototype)

benchmarks/noise_limit.py --fitted shows that, linearised at the true engine, fitting the speed
and all 28 nuisances of the union protocol leaves ~95% of a shallow crack's d′. This tries the
step that bound assumes: a Levenberg–Marquardt fit of those 29 parameters, from the nominal
engine at the reported speed (after a grid search over ±0.6% in speed), of the healthy model's
lines to the record's noisy lines, in the noise metric, with a weak prior of the protocol's
ranges. For each record it prints the fitted cost beside two costs known only in simulation: the
record's own noise energy (against its clean lines) and its cost against the true healthy twin
(noise + the crack's signature, d′²). A healthy fit that comes down to the noise energy has
explained the engine; a cracked one should keep the crack's excess. Misfiring cylinders are
outside the fitted model.

    OMP_NUM_THREADS=1 python benchmarks/model_updating_study.py [--records 24] [--workers 2]   # 5 min
    OMP_NUM_THREADS=1 python benchmarks/model_updating_study.py --config data/configs/realistic_union_intact_snr30.toml \
        --start nearest --library runs/union_intact.h5 [--neighbours 3]                          # 5 min

``--start nearest`` is a cheap global search: the fit starts from the stored parameters of the
``--neighbours`` healthy records of a training file (no misfire) nearest to the record in mean
squared log-line difference among those within ±60 rpm of its reported speed (each after a
7-point speed grid search; the best start by cost is kept), and has no prior (the start is
already an engine of the protocol). The fit stops when no step, down to a gradient step 10⁴
times damped, lowers the cost.

Result (24 records, docs/classifier.md): the fit reaches the noise floor on only 3 of 12 healthy records; the
others stop in local minima 10–50× above it. Where it converges, healthy records end 0.3–0.4 σ
below their noise energy and cracked ones above it, even 2.4–2.9% cracks (+2.8, +4.2 σ): the
route works where the fit does, and the fit needs a global search first. From the nearest
training records (intact union, 30 dB; "A simulator-in-the-loop detector" in docs/classifier.md):
5 of 12 healthy fits reach the noise floor with 3 neighbours, 4 of 12 with 20; the others stop
200–1,300 σ above it — the valleys are not found by starting from similar engines.
"""

import argparse
from dataclasses import replace
from multiprocessing import Pool
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

from simulate.generate import sample_lines, simulate_sample
from simulate.protocol import band_lines, draw_sample, load_config, sample_case

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "data" / "configs" / "realistic_union_snr30.toml"
# Parameter order: rpm, 4 cylinder peaks (MPa), 4 peak angles (°), 5 bearings, damping, dashpot, 12 sections.
STEP = np.array([1.0, *[0.005] * 4, *[0.1] * 4, *[1e-3] * 5, 1e-3, 1e-3, *[1e-3] * 12])
SCALE = np.array([15.0, *[1.5] * 4, *[2.0] * 4, *[0.2] * 5, 0.3, 0.3, *[0.02] * 12])  # prior half-ranges


def pack(d):
    return np.array([d.rpm, *np.array(d.cylinder_peak_pressure_pa) / 1e6, *d.cylinder_peak_angle_deg,
                     *d.bearing_stiffness_factors, d.damping_factor, d.dashpot_factor, *np.ravel(d.section_factors)])


def unpack(d, th):
    return replace(d, rpm=float(th[0]), cylinder_peak_pressure_pa=tuple(float(x) * 1e6 for x in th[1:5]),
                   cylinder_peak_angle_deg=tuple(float(x) for x in th[5:9]),
                   bearing_stiffness_factors=tuple(float(x) for x in th[9:14]),
                   damping_factor=float(th[14]), dashpot_factor=float(th[15]),
                   section_factors=tuple(tuple(float(x) for x in th[16 + 3 * j:19 + 3 * j]) for j in range(4)))


_LIBRARY = {}


def healthy_library(path):
    """A training file's healthy records without a misfire: (reported rpm, log lines, parameters
    in :func:`pack`'s order), read once per process."""
    if path not in _LIBRARY:
        from simulate.dataset import OK, open_dataset, read

        with open_dataset(path) as f:
            rows = np.flatnonzero((read(f, "meta/status") == OK) & (read(f, "labels/crack_present") == 0)
                                  & (read(f, "params/misfire_cylinder") == 0))
            p = [read(f, k)[rows] for k in ("params/rpm", "params/cylinder_peak_pressure_mpa",
                                             "params/cylinder_peak_angle_deg", "params/bearing_stiffness_factor",
                                             "params/damping_factor", "params/dashpot_factor", "params/section_factor")]
            theta = np.column_stack(p[:6] + [p[6].reshape(rows.size, -1)])
            _LIBRARY[path] = (read(f, "params/rpm_measured")[rows], np.log(read(f, "spectra")[rows].astype(np.float64)), theta)
    return _LIBRARY[path]


def fit_record(index: int, iterations: int = 6, config_path=CONFIG, library=None, neighbours: int = 3):
    config = load_config(config_path)
    d = draw_sample(config, index)
    n = band_lines(config.half_orders, config.max_hz, d.rpm, config.min_half_orders)
    s = simulate_sample(config, d)
    obs = s["spectra"][:, :n]
    sigma = np.sqrt(s["params/noise_line_rms"] ** 2 / 2)[:, None] * np.ones_like(obs)
    healthy_draw = replace(d, cracked=False, depth_ratio=0.0, misfire_cylinder=0)

    def lines(th):  # the record's band whatever the trial speed (the band follows the speed)
        case = sample_case(config, unpack(healthy_draw, th))
        case = replace(case, point=replace(case.point, band_half_orders=max(case.point.band_half_orders, n + 2)))
        return sample_lines(config, case, n)[2]

    nominal = pack(d)
    nominal[0] = d.rpm_measured
    nominal[1:5] = 5.5
    nominal[5:9] = config.engine.peak_pressure_angle_deg
    nominal[9:] = 1.0

    prior = 1.0 if library is None else 0.0  # a start from a training engine needs no pull to the nominal one

    def cost(th, a):
        r = ((obs - a) / sigma).ravel()
        return float(r @ r + prior * np.sum(((th - nominal) / SCALE) ** 2)), r

    if library is None:
        starts, grid = [nominal], np.linspace(-0.006, 0.006, 13)
    else:  # the nearest healthy training records by log-line distance, at a near speed
        lib_rpm, lib_log, lib_theta = healthy_library(library)
        near = np.flatnonzero(np.abs(lib_rpm - d.rpm_measured) < 60)
        dist = np.nanmean((lib_log[near][:, :, :n] - np.log(obs)[None]) ** 2, axis=(1, 2))
        starts, grid = [lib_theta[j] for j in near[np.argsort(dist)[:neighbours]]], np.linspace(-0.006, 0.006, 7)
    best = None
    for start in starts:
        for f in grid:  # speed first: the cost is many-valleyed in it
            th = start.copy()
            th[0] = d.rpm_measured * (1 + f)
            a = lines(th)
            c, r = cost(th, a)
            if best is None or c < best[0]:
                best = (c, th, a, r)
    c, th, a, r = best
    lam = 1e-2
    for _ in range(iterations):
        jac = np.array([((lines(th + np.eye(th.size)[i] * STEP[i]) - a) / sigma).ravel() / STEP[i]
                        for i in range(th.size)]).T * SCALE
        g = jac.T @ r - prior * (th - nominal) / SCALE
        h = jac.T @ jac + (prior if library is None else 1e-6) * np.eye(th.size)
        while lam < 1e4:
            step = np.linalg.solve(h + lam * np.diag(np.diag(h)), g)
            tn = th + step * SCALE
            an = lines(tn)
            cn, rn = cost(tn, an)
            if cn < c:
                th, a, c, r, lam = tn, an, cn, rn, max(lam / 3, 1e-4)
                break
            lam *= 10
    _, clean, twin = sample_lines(config, sample_case(config, d), n)
    noise_cost = float(np.sum(((obs - clean) / sigma) ** 2))  # the record's own noise energy
    twin_cost = float(np.sum(((obs - twin) / sigma) ** 2))  # + the crack's signature
    return index, d.cracked, d.depth_ratio, d.misfire_cylinder, obs.size, c, noise_cost, twin_cost


def _job(args):
    return fit_record(*args)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--records", type=int, default=24, help="half healthy, half cracked below 10%% (first of each)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--config", default=str(CONFIG), help="the protocol the records are drawn from")
    p.add_argument("--start", choices=("nominal", "nearest"), default="nominal")
    p.add_argument("--library", help="with --start nearest: a training file of the protocol's engines")
    p.add_argument("--neighbours", type=int, default=3)
    p.add_argument("--iterations", type=int, default=6)
    a = p.parse_args()
    if (a.start == "nearest") != (a.library is not None):
        p.error("--library goes with --start nearest, and only with it")
    config = load_config(a.config)
    healthy, cracked = [], []
    for i in range(config.samples):
        d = draw_sample(config, i)
        if a.library and d.misfire_cylinder:  # the library holds no misfiring engine to start from
            continue
        if not d.cracked and len(healthy) < a.records // 2:
            healthy.append(i)
        elif d.cracked and d.depth_ratio < 0.10 and len(cracked) < a.records // 2:
            cracked.append(i)
        if len(healthy) + len(cracked) >= a.records:
            break
    rows = []
    with Pool(a.workers) as pool:
        jobs = [(i, a.iterations, a.config, a.library, a.neighbours) for i in healthy + cracked]
        for row in pool.imap_unordered(_job, jobs):
            rows.append(row)
            print(f"  {len(rows)}/{len(healthy) + len(cracked)} records fitted", flush=True)
    print("record  cracked  a/h    misfire  lines   fitted cost   noise energy   vs true twin   (fitted − noise)/sqrt(2N)"
          "   (twin − noise)/sqrt(2N)")
    for i, c, depth, mis, n, fc, nc, tc in sorted(rows, key=lambda r: (r[1], r[0])):
        print(f"{i:6d}  {str(c):7s}  {depth:.3f}  {mis:7d}  {n:5d}   {fc:11.0f}   {nc:12.0f}   {tc:12.0f}   {(fc - nc) / np.sqrt(2 * n):+9.1f}"
              f"   {(tc - nc) / np.sqrt(2 * n):+9.1f}")
    h = np.array([(fc - nc) / np.sqrt(2 * n) for _, c, _, mis, n, fc, nc, tc in rows if not c and not mis])
    k = np.array([(fc - nc) / np.sqrt(2 * n) for _, c, _, mis, n, fc, nc, tc in rows if c and not mis])
    print(f"healthy records (no misfire) whose fit reached their noise energy (excess < 3): {(h < 3).sum()} of {h.size}; "
          f"cracked records with an excess below 50 (fit near their twin's cost): {(k < 50).sum()} of {k.size}, "
          f"excess {', '.join(f'{v:+.1f}' for v in sorted(k[k < 50]))}")


if __name__ == "__main__":
    main()
