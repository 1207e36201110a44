"""Is a deep end-web crack's depth ambiguous? A global check of what depth_limit.py bounds locally
(issue 7 study).

The shipped model sizes deep cracks at the end webs 5 and 34 far too shallow (a/h 0.4–0.5: bias
−8 and −12 points), while `depth_limit.py`'s Fisher bound, linearised at the true engine, says
their spectra fix a/h to ~0.1 points. A local bound cannot see a *global* ambiguity: another
engine of the protocol, with a shallower crack, whose lines are the same. This looks for one.

For each studied sample (cracked, of the chosen webs, a/h ≥ ``--min-depth``, no misfire; its
noise-free cracked lines A(a, θ) simulated as the generator does), the depth is held at the
model's estimate â and the speed and all 28 nuisances θ' are fitted (scipy's bounded
trust-region least squares, forward-difference Jacobians) from the true engine (where an ambiguity would be nearest), in the generator's noise metric σ:

    d_min(â) = min over θ' of ‖(A(â, θ') − A(a, θ)) / σ‖,

beside d(â, θ), the same distance with the engine left as it is. d_min is the record's evidence
against â with every nuisance free — in the units of noise_limit.py's d′: below ~3 the two
depths cannot be told apart at 30 dB (a physics limit), far above it the record rules â out and
the model's miss is its own (a learning limit). The fit is local to the true engine, so a
smaller d_min elsewhere is not excluded; the fitted θ' is also reported against the protocol's
box (the fit is bounded to it: a cylinder's peak 2.4–7.35 MPa, angles ±2°, the tolerances'
ranges, the speed within the tachometer's ±0.5%), and the largest |θ' − θ| in units of
model_updating_study.SCALE (the protocol's half-ranges about the nominal engine) is printed.

    OMP_NUM_THREADS=1 python benchmarks/depth_ambiguity.py --model RUN/model.pt --data TEST.h5
        [--config data/configs/realistic_union_intact_snr30.toml] [--webs 5,34] [--min-depth 0.3]
        [--records 16] [--iterations 5] [--workers 2]

Result (docs/classifier.md, "Deep end-web cracks: not a global ambiguity either"; the shipped model, the first 12 such
samples of the 30 dB set, 5 iterations, 10 min on one core): the model's estimates are 3–22 points
off (median 10; 11 of 12 too shallow), and the records rule every one out: d_min 27–469, median 69, none below
3 — the fit lowers d by 10–65% only. Near the true engine no nuisance makes the model's depth look
right: the miss is the network's.
"""

import argparse
import sys
from dataclasses import replace
from multiprocessing import Pool
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parent))
from model_updating_study import SCALE, STEP, pack, unpack  # noqa: E402  (a sibling study: the 29 parameters)

from simulate.crack import CRACK_MODELS, depth_limit  # noqa: E402
from simulate.generate import noise_variance_per_line, sample_lines  # noqa: E402
from simulate.protocol import band_lines, draw_sample, load_config, sample_case  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def protocol_box(config, rpm_measured: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the 29 parameters (model_updating_study.pack's order) the protocol can draw: the
    speed within the tachometer's jitter (a fifth more), each cylinder's peak from a weak one's
    share of the lowest peak to the highest peak plus its scatter, the angles and the tolerances'
    ranges (±0.6%, 2.4–7.35 MPa, ±2°, ±20 / 30 / 30 / 2% for the union protocol)."""
    j, angle = 1.2 * config.rpm_jitter, config.engine.peak_pressure_angle_deg
    p_lo = config.peak_pressure_range_pa[0] / 1e6 * config.weak_factor_range[0]
    p_hi = config.peak_pressure_range_pa[1] / 1e6 * (1 + config.pressure_scatter)
    tol = (config.bearing_stiffness_tolerance, config.damping_tolerance, config.dashpot_tolerance,
           config.section_tolerance)
    lo = np.array([rpm_measured * (1 - j), *[p_lo] * 4, *[angle - config.angle_scatter_deg] * 4,
                   *[1 - tol[0]] * 5, 1 - tol[1], 1 - tol[2], *[1 - tol[3]] * 12])
    hi = np.array([rpm_measured * (1 + j), *[p_hi] * 4, *[angle + config.angle_scatter_deg] * 4,
                   *[1 + tol[0]] * 5, 1 + tol[1], 1 + tol[2], *[1 + tol[3]] * 12])
    return lo, hi


def fit_at_depth(config_path: str, index: int, depth: float, iterations: int) -> dict:
    """d(â, θ) and d_min(â) of one draw, with the depth held at ``depth`` (= â)."""
    config = load_config(config_path)
    d = draw_sample(config, index)
    n = band_lines(config.half_orders, config.max_hz, d.rpm, config.min_half_orders)
    _, target, twin = sample_lines(config, sample_case(config, d), n)
    if not np.isfinite(d.snr_db):
        raise SystemExit(f"{config_path}: draws no noise; the distances are in units of the noise")
    sigma = np.sqrt(noise_variance_per_line(twin, d.snr_db))[:, None]
    trial = replace(d, depth_ratio=float(np.clip(depth, 0.02, depth_limit(CRACK_MODELS[config.crack_model])[0])))

    def lines(th):  # the record's band whatever the trial speed (the band follows the speed)
        case = sample_case(config, unpack(trial, th))
        case = replace(case, point=replace(case.point, band_half_orders=max(case.point.band_half_orders, n + 2)))
        return sample_lines(config, case, n)[1]

    def residual(th):
        return ((lines(th) - target) / sigma).ravel()

    lo, hi = protocol_box(config, d.rpm_measured)
    th0 = np.clip(pack(d), lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
    r0 = residual(th0)
    fit = least_squares(residual, th0, bounds=(lo, hi), x_scale=SCALE, diff_step=STEP / np.abs(th0),
                        method="trf", max_nfev=iterations) if iterations else None
    th, c = (th0, float(r0 @ r0)) if fit is None else (fit.x, 2.0 * float(fit.cost))
    start = float(np.linalg.norm(r0))
    return {"index": index, "element": d.element, "depth": d.depth_ratio, "estimate": float(depth), "rpm": d.rpm,
            "lines": int(r0.size), "d_engine_kept": start, "d_min": float(np.sqrt(c)),
            "max_shift_over_range": float(np.max(np.abs(th - pack(d)) / SCALE))}


def _job(args):
    return fit_at_depth(*args)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--model", required=True)
    p.add_argument("--data", required=True, help="the protocol's test file the model is scored on")
    p.add_argument("--config", default=str(ROOT / "data" / "configs" / "realistic_union_intact_snr30.toml"))
    p.add_argument("--webs", default="5,34")
    p.add_argument("--min-depth", type=float, default=0.3)
    p.add_argument("--records", type=int, default=16)
    p.add_argument("--iterations", type=int, default=5)
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    from model_metrics import model_scores

    scored, t, webs = model_scores(args.model, args.data)
    config = load_config(args.config)
    keep = {int(w) for w in args.webs.split(",")}
    jobs = []
    for k in np.argsort(t["sample"]):
        if not t["cracked"][k] or webs[t["web"][k]] not in keep or t["depth"][k] < args.min_depth:
            continue
        d = draw_sample(config, int(t["sample"][k]))
        if abs(d.depth_ratio - t["depth"][k]) > 1e-9:
            raise SystemExit(f"{args.data}: sample {t['sample'][k]} is not {args.config}'s draw: another protocol or seed")
        if d.misfire_cylinder:
            continue  # the 29 fitted parameters do not include a misfire
        jobs.append((args.config, int(t["sample"][k]), float(scored.depth[k]), args.iterations))
        if len(jobs) >= args.records:
            break
    rows = []
    with Pool(args.workers) as pool:
        for row in pool.imap_unordered(_job, jobs):
            rows.append(row)
            print(f"  {len(rows)}/{len(jobs)} records fitted", file=sys.stderr, flush=True)
    rows.sort(key=lambda r: r["index"])
    print("sample  web   a/h    â     rpm   lines   d(â, θ)   d_min(â)   max |θ'−θ|/SCALE (in the box)")
    for r in rows:
        print(f"{r['index']:6d}  {r['element']:3d}  {r['depth']:.3f}  {r['estimate']:.3f}  {r['rpm']:5.0f}  {r['lines']:5d}"
              f"  {r['d_engine_kept']:8.1f}  {r['d_min']:9.1f}   {r['max_shift_over_range']:6.2f}")
    dm = np.array([r["d_min"] for r in rows])
    err = np.array([100 * abs(r["estimate"] - r["depth"]) for r in rows])
    print(f"{len(rows)} records, model error median {np.median(err):.1f} points; d_min median {np.median(dm):.1f}, "
          f"{int(np.sum(dm < 3))} below 3 (the two depths indistinguishable at the record's noise)")


if __name__ == "__main__":
    main()
