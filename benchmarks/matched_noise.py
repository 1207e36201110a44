"""A dataset file re-measured with another file's noise per line (issue 7's band comparison).

simulate.generate.add_noise shares a sample's SNR over the lines it carries, so at the same SNR a
wider band (realistic_wide*.toml: 6 kHz) also puts less noise on each line than a narrower one
(realistic_union_intact*.toml). To compare the bands with the same sensor — the same noise floor
on every line — this copies SRC to OUT with each sample's lines given fresh circular noise of
the missing power, so that every line carries at least REF's noise RMS for the same draw
(learn.data.raise_line_noise: exact in law). Where SRC's channel already carries more noise than
REF's (its wider band holding much of the power: ~10% of samples in the bending-y channels),
noise cannot be removed and the line keeps SRC's — so OUT is never less noisy than REF: a
conservative comparison for SRC. SRC and REF must hold the same draws (the same ``axes/sample``
in the same order).

    python benchmarks/matched_noise.py runs/wide_snr30.h5 runs/union_intact_snr30.h5 --out runs/wide_snr30_union_noise.h5
"""

import argparse
import shutil
import sys
from pathlib import Path

import simulate  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import h5py
import numpy as np

from learn.data import raise_line_noise
from simulate.dataset import open_dataset
from simulate.errors import InputError


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("src")
    p.add_argument("ref")
    p.add_argument("--out", required=True)
    p.add_argument("--seed", type=int, default=0, help="seed of the added noise")
    args = p.parse_args()
    try:
        rematch(args)
    except InputError as exc:  # a foreign, incomplete or corrupted file: one line, no traceback
        raise SystemExit(f"error: {exc}") from None


def rematch(args):
    with open_dataset(args.src) as s, open_dataset(args.ref) as r:
        if not np.array_equal(s["axes/sample"][...], r["axes/sample"][...]):
            raise SystemExit(f"{args.ref}: its samples are not {args.src}'s draws, in the same order")
        rms_src, rms_ref = s["params/noise_line_rms"][...], r["params/noise_line_rms"][...]
    ok = np.isfinite(rms_src).all(1) & np.isfinite(rms_ref).all(1)  # failed samples in either file stay as SRC has them
    noisier = rms_src[ok] > rms_ref[ok]  # (samples, channels) where SRC keeps its own, larger noise
    out = Path(args.out)
    tmp = out.with_name(out.name + ".part")  # never a complete-looking partial file
    shutil.copyfile(args.src, tmp)
    try:
        renoise(tmp, ok, rms_src, rms_ref, args)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(out)
    print(f"{out}: {int(ok.sum())} samples re-measured with {Path(args.ref).name}'s noise per line; noise RMS "
          f"raised by a median {np.median(np.maximum(rms_ref[ok] / rms_src[ok], 1.0), axis=0).round(3)}× per channel; "
          f"{100 * noisier.mean(axis=0).round(3)}% of samples per channel keep their own larger noise", file=sys.stderr)


def renoise(tmp, ok, rms_src, rms_ref, args):
    rng = np.random.default_rng(args.seed)
    with h5py.File(tmp, "r+") as f:
        data = f["spectra"]
        chunk = data.chunks[0]
        for start in range(0, data.shape[0], chunk):
            rows = slice(start, min(start + chunk, data.shape[0]))
            block, good = data[rows], ok[rows]
            extra = np.sqrt(np.maximum(rms_ref[rows] ** 2 - rms_src[rows] ** 2, 0.0))
            block[good] = raise_line_noise(block[good], extra[good], rng)
            data[rows] = block
        rms = np.where(ok[:, None], np.maximum(rms_ref, rms_src), rms_src)
        f["params/noise_line_rms"][...] = rms
        f.attrs["matched_noise"] = f"{Path(args.src).name} with the noise per line of {Path(args.ref).name} (seed {args.seed})"


if __name__ == "__main__":
    main()
