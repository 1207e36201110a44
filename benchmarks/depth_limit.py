"""How far noise and the engine-to-engine nuisances limit crack *sizing* (issue 7's depth MAE
target): the local Cramér–Rao bound on a/h and the Bayes MAE it allows, per web and depth band.

For each cracked sample of a protocol this simulates the engine as `crankcrack generate` does
(the same draw, the lines without their noise) and differentiates the cracked lines A by finite
differences: in depth (central, ±``--depth-step``) and in every parameter a sizing method would
have to fit from the same record — the true speed and the nuisances the protocol draws
(`noise_limit.nuisance_variants`: cylinder pressures and angles, bearings, damping, dashpots,
sections; 29 for the union protocol). In the noise metric of the generator (complex Gaussian of
variance p per line and component, `simulate.generate.noise_variance_per_line`; the amplitudes
taken Gaussian, as in `noise_limit.py`), the Fisher information on a/h with those parameters
fitted is ‖(I − P_J) ∂A/∂a‖², P_J the projection on the nuisance derivatives: σ_a = 1 / that
norm is the smallest standard deviation an unbiased sizing can reach, linearised at the sample's
own engine, with the web known. Three such σ_a are printed: the twin known (noise only), the
speed fitted, speed and every nuisance fitted.

σ_a is a local bound: an unbiased sizing of a crack whose σ_a is 20 points does not exist, but a
biased one, held inside the protocol's depth range, does better. The Bayes MAE below is the
error of the best sizing under this linear Gaussian model with the protocol's own uniform prior
on a/h: the posterior median given an efficient estimate x ~ N(a, σ_a²), E|median − a|, by
Gauss–Hermite quadrature over x. With no information it is the prior's (12 points for
U(0.02, 0.5)); with σ_a → 0 it is √(2/π) σ_a. Its mean over the cracked samples is the depth MAE
no method can beat on this protocol, to first order — optimistic, since the web is given and the
fit is linearised at the true engine.

With ``--model RUN/model.pt --data TEST.h5`` (a file of the same protocol, e.g. the 30 dB set)
the model's own absolute depth error on the same samples is printed beside the bound.

    OMP_NUM_THREADS=1 python benchmarks/depth_limit.py [--config data/configs/realistic_union_intact_snr30.toml]
        [--draws 400] [--webs 5,34] [--workers 2] [--model RUN/model.pt --data TEST.h5] [--json OUT.json]
    python benchmarks/depth_limit.py --rows OUT.json --model OTHER/model.pt --data TEST.h5   # the bounds of a
        previous run's JSON, beside another model (no simulation)
"""

import argparse
import json
import math
import sys
from dataclasses import replace
from multiprocessing import Pool
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np
from scipy.stats import truncnorm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from noise_limit import nuisance_columns  # noqa: E402  (a sibling study script)

from simulate.crack import CRACK_MODELS, depth_limit  # noqa: E402
from simulate.generate import noise_variance_per_line, sample_lines  # noqa: E402
from simulate.protocol import band_lines, draw_sample, load_config, sample_case  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BANDS = (0.02, 0.05, 0.10, 0.15, 0.20, 0.30, 0.40, 0.50)


def _cracked(config, draw, n_band) -> np.ndarray:
    """The cracked lines of a draw, without noise, (channels, n_band)."""
    return sample_lines(config, sample_case(config, draw), n_band)[1]


def depth_information(config, draw, depth_step: float) -> dict:
    """σ_a (a/h) of one cracked draw: twin known, speed fitted, speed and nuisances fitted."""
    n_band = band_lines(config.half_orders, config.max_hz, draw.rpm, config.min_half_orders)
    _, cracked, twin = sample_lines(config, sample_case(config, draw), n_band)
    sigma = np.sqrt(noise_variance_per_line(twin, draw.snr_db))[:, None] * np.ones_like(twin)
    top = depth_limit(CRACK_MODELS[config.crack_model])[0]
    hi = min(draw.depth_ratio + depth_step, top)
    lo = draw.depth_ratio - depth_step
    d_depth = (_cracked(config, replace(draw, depth_ratio=hi), n_band)
               - _cracked(config, replace(draw, depth_ratio=lo), n_band)) / (hi - lo)
    _, jac = nuisance_columns(config, draw, n_band, lines=_cracked, base=cracked)
    g = (d_depth / sigma).ravel()
    jac = jac / sigma.ravel()[:, None]

    def outside(columns):  # ‖(I − P)g‖: the part of the depth signature no fitted column explains
        if columns.shape[1] == 0:
            return float(np.linalg.norm(g))
        coef, *_ = np.linalg.lstsq(columns, g, rcond=None)
        return float(np.linalg.norm(g - columns @ coef))

    return {"index": draw.index, "element": draw.element, "depth": draw.depth_ratio, "rpm": draw.rpm,
            "sigma_twin": 1.0 / max(outside(jac[:, :0]), 1e-300),
            "sigma_speed": 1.0 / max(outside(jac[:, :1]), 1e-300),
            "sigma_all": 1.0 / max(outside(jac), 1e-300)}


def bayes_mae(depth: np.ndarray, sigma: np.ndarray, prior: tuple[float, float], nodes: int = 48) -> np.ndarray:
    """E|posterior median − a| for x ~ N(a, σ²) and a uniform prior on ``prior`` (per sample)."""
    t, w = np.polynomial.hermite.hermgauss(nodes)
    a, s = depth[:, None], np.maximum(sigma, 1e-12)[:, None]
    x = a + math.sqrt(2.0) * s * t[None, :]
    median = truncnorm.median((prior[0] - x) / s, (prior[1] - x) / s, loc=x, scale=s)
    return (np.abs(median - a) * w[None, :]).sum(axis=1) / math.sqrt(math.pi)


def _job(args):
    config_path, index, step = args
    config = load_config(config_path)
    return depth_information(config, draw_sample(config, index), step)


def model_errors(model_path, data_path, rows) -> np.ndarray:
    """The model's |depth error| (points) on the studied samples, matched by draw index."""
    from model_metrics import model_scores

    scored, t, _ = model_scores(model_path, data_path)  # over the file's simulated rows, in order
    position = {int(i): k for k, i in enumerate(t["sample"])}
    err = np.full(len(rows), np.nan)
    for n, r in enumerate(rows):
        k = position.get(r["index"])
        if k is None:
            continue
        if abs(t["depth"][k] - r["depth"]) > 1e-9 or not t["cracked"][k]:
            raise SystemExit(f"{data_path}: sample {r['index']} is not the config's draw (depth "
                             f"{t['depth'][k]:.4f} against {r['depth']:.4f}): another protocol or seed")
        err[n] = 100.0 * abs(scored.depth[k] - r["depth"])
    return err


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--config", default=str(ROOT / "data" / "configs" / "realistic_union_intact_snr30.toml"))
    p.add_argument("--draws", type=int, default=400, help="protocol samples drawn (the cracked ones are studied)")
    p.add_argument("--webs", default=None, help="comma-separated web elements to keep (default: all)")
    p.add_argument("--depth-step", type=float, default=0.005, help="central-difference step in a/h")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--model", help="RUN/model.pt: print its depth error on the same samples")
    p.add_argument("--data", help="the test file of this protocol the model is scored on")
    p.add_argument("--json", metavar="OUT.json")
    p.add_argument("--rows", metavar="OUT.json", help="reuse the bounds a previous run wrote with --json")
    args = p.parse_args()
    if bool(args.model) != bool(args.data):
        p.error("--model and --data go together")
    config = load_config(args.config)
    webs = None if args.webs is None else {int(w) for w in args.webs.split(",")}
    draws = [d for d in (draw_sample(config, i) for i in range(min(args.draws, config.samples)))
             if d.cracked and (webs is None or d.element in webs)]
    print(f"{Path(args.config).name}: {len(draws)} cracked samples among the first {args.draws}"
          + (f", webs {sorted(webs)}" if webs else ""), flush=True)
    rows = []
    if args.rows:
        keep = {d.index for d in draws}
        rows = [r for r in json.loads(Path(args.rows).read_text()) if r["index"] in keep]
        print(f"bounds of {len(rows)} of them from {args.rows}", flush=True)
    else:
        with Pool(args.workers) as pool:
            for i, r in enumerate(pool.imap(_job, [(args.config, d.index, args.depth_step) for d in draws])):
                rows.append(r)
                if (i + 1) % 20 == 0:
                    print(f"  {i + 1}/{len(draws)}", flush=True)
    depth = np.array([r["depth"] for r in rows])
    element = np.array([r["element"] for r in rows])
    sig = {k: 100.0 * np.array([r[f"sigma_{k}"] for r in rows]) for k in ("twin", "speed", "all")}
    mae = {k: 100.0 * bayes_mae(depth, v / 100.0, config.depth_range) for k, v in sig.items()}
    model = model_errors(args.model, args.data, rows) if args.model else None
    for n, r in enumerate(rows):
        r.update({f"bayes_mae_{k}_pct": float(mae[k][n]) for k in mae})
        if model is not None:
            r["model_abs_error_pct"] = None if math.isnan(model[n]) else float(model[n])

    def line(label, m):
        text = (f"{label:12s} {m.sum():5d}   {np.median(sig['twin'][m]):7.3f} {np.median(sig['speed'][m]):7.3f} "
                f"{np.median(sig['all'][m]):7.3f}    {mae['twin'][m].mean():6.2f} {mae['speed'][m].mean():6.2f} "
                f"{mae['all'][m].mean():6.2f}")
        if model is not None:
            ok = m & ~np.isnan(model)
            text += f"    {model[ok].mean():6.2f} ({ok.sum()})" if ok.any() else "        —"
        print(text)

    print("σ_a in points of a/h (median) and the Bayes MAE it allows (mean), with: the twin known / the speed"
          " fitted / speed and nuisances fitted" + ("; the model's MAE on the same samples" if model is not None else ""))
    print("             n      σ twin  σ speed  σ all     MAE twin  speed    all" + ("    model" if model is not None else ""))
    line("all", np.ones(depth.size, bool))
    for lo, hi in zip(BANDS[:-1], BANDS[1:]):
        m = (depth >= lo) & (depth < hi)
        if m.any():
            line(f"a/h {lo:.2f}–{hi:.2f}", m)
    for e in np.unique(element):
        line(f"web {e}", element == e)
    for e in np.unique(element):
        m = (element == e) & (depth >= 0.2)
        if m.any():
            line(f"web {e} ≥0.2", m)
    blind = np.flatnonzero(sig["twin"] > 100.0)  # no depth information: the crack never opened
    print(f"no depth information (σ_a > 100 points even with the twin known): {blind.size} of {len(rows)}"
          + "".join(f"; sample {rows[i]['index']} (web {rows[i]['element']}, a/h {rows[i]['depth']:.3f}, "
                    f"{rows[i]['rpm']:.0f} rpm)" for i in blind))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
