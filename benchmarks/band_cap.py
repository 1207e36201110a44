"""A dataset file with its band capped at a frequency: every line above MAX_HZ at each sample's
speed blanked, as the generator leaves the lines above ``spectra.max_hz`` (issue 7; docs/validation.md, "The
4-cylinder crankshaft's modes to 6 kHz, by shape").

Why: the union protocol carries 240 half-orders above 1,500 rpm, up to 6 kHz at 3,000 rpm, and
above 3 kHz the beam crankshaft's modes have a 3D-solid partner only about half the time. Training
and testing on a copy capped at 3 kHz says how much of the classifier's figures rest on that band.
The lines kept are SRC's own, noise included (the same sensor: the generator's SNR, shared over
the lines carried, is SRC's), so the copy is what a protocol with ``max_hz = MAX_HZ`` and no
``min_half_orders`` would give but for the noise on the lines kept.

    python benchmarks/band_cap.py runs/union_intact.h5 --max-hz 3000 --out runs/union_cap3k.h5
"""

import argparse
import hashlib
import re
import shutil
import sys
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import h5py
import numpy as np

from simulate.dataset import open_dataset
from simulate.errors import InputError


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("src")
    p.add_argument("--max-hz", type=float, required=True, help="blank every line above this frequency")
    p.add_argument("--out", required=True)
    args = p.parse_args()
    if not args.max_hz > 0:
        raise SystemExit(f"error: --max-hz {args.max_hz:g}: must be > 0")
    try:
        cap(args)
    except InputError as exc:  # a foreign, incomplete or corrupted file: one line, no traceback
        raise SystemExit(f"error: {exc}") from None


def cap(args):
    with open_dataset(args.src) as f:
        rpm = f["params/rpm"][...]  # the simulated speed: the generator's band follows it (simulate/generate.py)
        config = str(f.attrs["config_toml"])
    out = Path(args.out)
    tmp = out.with_name(out.name + ".part")  # never a complete-looking partial file
    shutil.copyfile(args.src, tmp)
    try:
        blanked = blank(tmp, rpm, config, args)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(out)
    print(f"{out}: lines above {args.max_hz:g} Hz blanked, {blanked} lines in all "
          f"({blanked / max(rpm.size, 1):.0f} per sample on average, over every channel)", file=sys.stderr)


def blank(tmp, rpm, config, args) -> int:
    with h5py.File(tmp, "r+") as f:
        data = f["spectra"]
        k = np.arange(1, data.shape[2] + 1)
        chunk = data.chunks[0]
        total = 0
        for start in range(0, data.shape[0], chunk):
            rows = slice(start, min(start + chunk, data.shape[0]))
            block = data[rows]
            speed = rpm[rows]
            above = k[None, :] * np.where(np.isfinite(speed), speed, 0.0)[:, None] / 120.0 > args.max_hz
            hit = above[:, None, :] & np.isfinite(block)
            total += int(hit.sum())
            block[hit] = np.nan
            data[rows] = block
        # the file's protocol now says the band it holds (learn reads spectra.max_hz, min_half_orders)
        config = re.sub(r"(?m)^(\s*max_hz\s*=\s*)[^#\n]*", rf"\g<1>{args.max_hz:g}", config)
        config = re.sub(r"(?m)^(\s*min_half_orders\s*=\s*)[^#\n]*", r"\g<1>0", config)
        f.attrs["config_toml"] = config
        # the digest simulate.protocol gives a protocol's text (a resume must not take this file for its source)
        f.attrs["config_sha256"] = hashlib.sha256(f"{config}\n# samples = {int(f.attrs['n_samples'])}".encode()).hexdigest()
        f.attrs["band_cap"] = f"{Path(args.src).name} with every line above {args.max_hz:g} Hz blanked"
    return total


if __name__ == "__main__":
    main()
