"""Each cracked training sample's own crack signature, for transplanting onto other engines (issue 7 study).

A crack adds to an engine's lines: the cracked run's complex lines minus those of the same engine
with the crack held shut (the healthy twin the fast solver already solves: SimulationResult.
closed_line_phasors), in the file's convention Z_k = A_k e^{iφ_k} = 2 c_k. This script simulates the
cracked samples of a `--store-phases` file's training split (or, with ``--every-split``, of every
split: training then takes its own split's only) again, exactly as the generator made
them (simulate.generate.sample_signature: same draw, case and solver settings; each checked against
the file's stored clean crack index), and writes their signatures clean — without the record's noise — for
`signature_transplant` in training (learn/train.py): a cracked sample's signature added to
another healthy training engine's noisy lines at nearly the same speed.

    OMP_NUM_THREADS=1 python benchmarks/crack_signatures.py runs/union_intact.h5 \\
        --config data/configs/realistic_union_intact.toml --max-depth 0.2 --out runs/signatures.npz --workers 2
    OMP_NUM_THREADS=1 python benchmarks/crack_signatures.py runs/union_intact.h5 \\
        --config data/configs/realistic_union_intact.toml --min-depth 0.2 --max-depth 0.5 \\
        --add-to runs/signatures.npz --out runs/signatures_all.npz --workers 2     # every cracked training sample
"""

import argparse
import sys
import time
from dataclasses import replace
from multiprocessing import Pool
from pathlib import Path

import learn  # noqa: F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import numpy as np

from learn.data import dataset_hash, read_table, split_indices
from simulate.generate import sample_signature
from simulate.protocol import draw_sample, load_config

_CONFIG = {}


def _init(config_path: str, samples: int):
    _CONFIG["c"] = replace(load_config(config_path), samples=samples)


def signature(row: int):
    """(row, signature (channels, K) complex, clean crack index per channel, steady) of one file row."""
    config = _CONFIG["c"]
    return (row, *sample_signature(config, draw_sample(config, row)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", help="a --store-phases dataset file")
    ap.add_argument("--config", required=True, help="the protocol that made it (its samples count is the file's)")
    ap.add_argument("--seed", type=int, default=0, help="the training split's seed (crankcrack train --seed)")
    ap.add_argument("--every-split", action="store_true",
                    help="every cracked sample of the file, not only the seed's training split: one file for any "
                         "split's training (the speed split's and other seeds'); training uses its own split's only")
    ap.add_argument("--max-depth", type=float, default=0.2, help="only cracks with a/h at most this")
    ap.add_argument("--min-depth", type=float, default=0.0, help="... and above this (to add to an earlier file)")
    ap.add_argument("--add-to", metavar="NPZ", help="an earlier output: its signatures are kept and written with the new")
    ap.add_argument("--out", required=True, help="NPZ: rows, signatures (n, channels, K) complex64")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--limit", type=int, help="only the first N such samples (a quick check)")
    args = ap.parse_args()
    import h5py

    table = read_table(args.data)
    data_sha256 = dataset_hash(args.data)  # written beside the signatures: transplant_pool refuses another file's
    if args.add_to:  # checked before the long run: an earlier output of another dataset cannot be merged
        with np.load(args.add_to) as z:
            if "dataset_sha256" in z and str(z["dataset_sha256"]) != data_sha256:
                raise SystemExit(f"--add-to {args.add_to}: made from another dataset than {args.data}")
    tr = np.arange(len(table)) if args.every_split else split_indices(table, args.seed)[0]
    pick = tr[table.cracked[tr] & (table.depth[tr] <= args.max_depth) & (table.depth[tr] > args.min_depth)]
    rows = np.sort(table.index[pick])[: args.limit]
    with h5py.File(args.data, "r") as f:
        samples = int(f.attrs["n_samples"])
        stored_index = f["meta/crack_index_clean"][:]
    print(f"{Path(args.data).name}: {rows.size} cracked {'' if args.every_split else 'training '}samples with {args.min_depth} < a/h ≤ {args.max_depth} "
          f"({'every split' if args.every_split else f'seed {args.seed} split'}); {args.workers} workers", file=sys.stderr, flush=True)
    started = time.perf_counter()
    out_rows, sigs, worst = [], [], 0.0
    with Pool(args.workers, initializer=_init, initargs=(args.config, samples)) as pool:
        for n, (row, sig, index, steady) in enumerate(pool.imap(signature, rows, chunksize=8), 1):
            # The same sample as the file's: its clean crack index to the digits the file keeps.
            dev = float(np.max(np.abs(index - stored_index[row]) / np.maximum(np.abs(stored_index[row]), 1e-30)))
            if not steady or dev > 1e-6:
                raise SystemExit(f"row {row}: not the file's sample (crack index off by {dev:.2g}, steady {steady})")
            worst = max(worst, dev)
            out_rows.append(row)
            sigs.append(sig)
            if n % 200 == 0 or n == rows.size:
                rate = n / (time.perf_counter() - started)
                print(f"  {n}/{rows.size}  {rate:.2f}/s  ~{(rows.size - n) / rate / 60:.0f} min left",
                      file=sys.stderr, flush=True)
    if args.add_to:
        with np.load(args.add_to) as z:
            out_rows, sigs = list(z["rows"]) + out_rows, list(z["signatures"]) + sigs
        order = np.argsort(out_rows)
        out_rows, sigs = [out_rows[i] for i in order], [sigs[i] for i in order]
    tmp = Path(args.out).with_suffix(".tmp.npz")
    np.savez(tmp, rows=np.array(out_rows), signatures=np.array(sigs), max_depth=args.max_depth,
             seed=-1 if args.every_split else args.seed, dataset_sha256=data_sha256)
    tmp.replace(args.out)
    print(f"{args.out}: {len(out_rows)} signatures, crack index within {worst:.1g} of the file's; "
          f"{time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    sys.exit(main())
