"""Where a shallow crack's signature lies in frequency, and what a wider band shows (issue 7).

For the cracked draws of a protocol with a/h in [--min-depth, --max-depth), this simulates each
engine as `crankcrack generate` does, but with the lines up to the wide protocol's band
(``--wide``, default `realistic_wide_snr30.toml`: 6 kHz), and measures the twin-oracle d′ of
`noise_limit.py` (d′² = Σ (A_cracked − A_twin)² / p over channels and lines) on

- the narrow protocol's band (``--config``, default `realistic_union_intact_snr30.toml`: 3 kHz,
  at least 240 half-orders), and
- the wide band, both with the narrow protocol's noise per line ("same sensor": the noise floor a
  line carries does not depend on how many lines are analysed) and with the wide protocol's own
  (simulate.generate.noise_variance_per_line shares the SNR over the lines carried, so a wider
  band at the same SNR also lowers each line's noise);
- with ``--fitted``, d′ with the speed and every nuisance the protocol draws fitted from the same
  record (noise_limit.py's linear-Gaussian bound, derivatives over the wide band): what of the
  signature no change of the healthy engine mimics, to first order.

Sample i is the same engine, crack and operating point in both protocols (same seed and draws).
Per speed bin it prints the median d′ and the mean bound POD Φ(d′ − z) at 1% false alarms.

    OMP_NUM_THREADS=1 python benchmarks/band_information.py [--draws 600] [--fitted] [--workers 2]
"""

import argparse
import math
import sys
from dataclasses import fields
from multiprocessing import Pool
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np
from scipy.stats import norm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from noise_limit import nuisance_columns  # noqa: E402  (a sibling study script)

from simulate.generate import noise_variance_per_line, sample_lines  # noqa: E402
from simulate.protocol import band_lines, draw_sample, load_config, sample_case  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SPEED_BINS = (600.0, 1200.0, 1800.0, 2400.0, 3000.0)
BAND_FIELDS = {"half_orders", "max_hz", "min_half_orders", "samples", "text", "source"}
COLUMNS = ("narrow band", "wide, same noise/line", "wide, own SNR")


def band_dprimes(narrow, wide, index: int, fitted: bool) -> dict:
    """One draw's d′ on the narrow band and on the wide band (both noise levels); with ``fitted``,
    also each with every nuisance fitted. The draw is the narrow protocol's (the same in both)."""
    draw = draw_sample(narrow, index)
    n_narrow = band_lines(narrow.half_orders, narrow.max_hz, draw.rpm, narrow.min_half_orders)
    n_wide = band_lines(wide.half_orders, wide.max_hz, draw.rpm, wide.min_half_orders)
    if n_wide < n_narrow:
        raise SystemExit(f"--wide carries fewer lines than --config at {draw.rpm:.0f} rpm ({n_wide} < {n_narrow})")
    _, cracked, twin = sample_lines(wide, sample_case(wide, draw), n_wide)
    p_narrow = noise_variance_per_line(twin[:, :n_narrow], draw.snr_db)  # (channels,), the narrow file's noise
    p_wide = noise_variance_per_line(twin, draw.snr_db)
    delta = cracked - twin
    out = {"rpm": draw.rpm, "depth": draw.depth_ratio, "web": draw.element,
           "twin": (math.sqrt(float(np.sum(delta[:, :n_narrow] ** 2 / p_narrow[:, None]))),
                    math.sqrt(float(np.sum(delta ** 2 / p_narrow[:, None]))),
                    math.sqrt(float(np.sum(delta ** 2 / p_wide[:, None]))))}
    if fitted:
        _, jac = nuisance_columns(wide, draw, n_wide)  # (channels·n_wide, parameters)
        jac = jac.reshape(len(wide.channels), n_wide, -1)

        def outside(lines: int, p: np.ndarray) -> float:  # ‖(I − P_J) Δ‖ in the noise metric
            s = np.sqrt(p)[:, None]
            d = (delta[:, :lines] / s).ravel()
            j = (jac[:, :lines] / s[:, :, None]).reshape(d.size, -1)
            coef, *_ = np.linalg.lstsq(j, d, rcond=None)
            return float(np.linalg.norm(d - j @ coef))

        out["fitted"] = (outside(n_narrow, p_narrow), outside(n_wide, p_narrow), outside(n_wide, p_wide))
    return out


def _job(args):
    narrow_path, wide_path, index, fitted = args
    narrow, wide = load_config(narrow_path), load_config(wide_path)
    return band_dprimes(narrow, wide, index, fitted)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default=str(ROOT / "data" / "configs" / "realistic_union_intact_snr30.toml"))
    p.add_argument("--wide", default=str(ROOT / "data" / "configs" / "realistic_wide_snr30.toml"))
    p.add_argument("--draws", type=int, default=600, help="protocol draws scanned (the cracked ones in the depth range are simulated)")
    p.add_argument("--min-depth", type=float, default=0.02)
    p.add_argument("--max-depth", type=float, default=0.10)
    p.add_argument("--false-alarm", type=float, default=0.01)
    p.add_argument("--fitted", action="store_true", help="also with speed and every nuisance fitted (~30 runs a draw)")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    narrow, wide = load_config(args.config), load_config(args.wide)
    differ = [f.name for f in fields(narrow) if f.name not in BAND_FIELDS and getattr(narrow, f.name) != getattr(wide, f.name)]
    if differ:  # anything but the band changes the draws or the engines: sample i would not be the same
        raise SystemExit(f"--config and --wide differ in more than the band: {', '.join(differ)}")
    picked = [i for i in range(args.draws) if (d := draw_sample(narrow, i)).cracked
              and args.min_depth <= d.depth_ratio < args.max_depth]
    print(f"{Path(args.config).name} against {Path(args.wide).name}: {len(picked)} cracked draws with "
          f"{args.min_depth:g} ≤ a/h < {args.max_depth:g} among the first {args.draws}", flush=True)
    jobs = [(args.config, args.wide, i, args.fitted) for i in picked]
    rows = []
    with Pool(args.workers) as pool:
        for n, r in enumerate(pool.imap(_job, jobs), 1):
            rows.append(r)
            if n % 20 == 0:
                print(f"  {n}/{len(jobs)}", flush=True)
    z = norm.ppf(1.0 - args.false_alarm)
    rpm = np.array([r["rpm"] for r in rows])
    for key, title in (("twin", "twin known"), ("fitted", "speed and every nuisance fitted")):
        if key not in rows[0]:
            continue
        d = np.array([r[key] for r in rows])
        print(f"\nd′ ({title}), median, and bound POD at {100 * args.false_alarm:g}% false alarms:")
        print(f"  {'rpm':>11}  {'n':>4}  " + "  ".join(f"{c:>22}" for c in COLUMNS))
        for lo, hi in list(zip(SPEED_BINS[:-1], SPEED_BINS[1:])) + [(SPEED_BINS[0], SPEED_BINS[-1])]:
            m = (rpm >= lo) & (rpm <= hi)
            if m.any():
                cells = [f"{np.median(d[m, c]):9.1f} (POD {norm.cdf(d[m, c] - z).mean():.2f})" for c in range(3)]
                print(f"  {lo:5.0f}–{hi:<5.0f}  {m.sum():4d}  " + "  ".join(f"{c:>22}" for c in cells))


if __name__ == "__main__":
    main()
