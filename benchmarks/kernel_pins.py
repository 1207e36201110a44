"""Does the kernel family change the bits? (simulate/numerics.py: why crankcrack pins them.)

On one machine, swaps each library's kernels by its environment variable and compares the result
with the pinned run's, bit for bit: a few samples of a dataset protocol (numpy's and scipy's
OpenBLAS: the simulation) and the test suite's tiny model trained on its learnable set (torch's
own kernels, oneDNN, MKL). A variant that gives other bits here is one whose CPU-chosen default
would make a dataset or a model differ between two machines; the unpinned run is the libraries'
own choice on this CPU, so it shows what the pins change here. Each run is a fresh interpreter.

    python benchmarks/kernel_pins.py [--config data/configs/realistic_union_intact.toml] [--samples 8]

Result (2026-12-22, an AMD EPYC with AVX2 and no AVX-512, whose OpenBLAS picks Haswell kernels
itself; 3.5 min): the 8 samples' spectra are identical pinned, unpinned and with OpenBLAS's Zen
kernels (which are its Haswell ones), and differ by up to 1.76e-5 (relative) with its SandyBridge
kernels, by 4.1e-6 with numpy's own loops at their SSE4.2 baseline; the tiny model's weights
differ from the pinned run's in every other variant — by 4.5e-8 unpinned and with MKL out of its
reproducible mode (the one pin that changes this machine's bits), 9.2e-7 with torch's default
kernels, 7.7e-7 with oneDNN at SSE4.1, 1.8e-6 in MKL's compatible branch (docs/classifier.md,
"Bit-identity across machines").
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simulate.numerics import PINS  # noqa: E402

GENERATE = """
import sys, json
sys.path.insert(0, {root!r})
from simulate.generate import generate
from simulate.protocol import load_config
from simulate.numerics import blas_core
import dataclasses
cfg = load_config({config!r})
cfg = dataclasses.replace(cfg, samples={samples}, chunk_size=min(cfg.chunk_size, {samples}))
generate(cfg, {out!r}, workers=1, progress=False)
print(json.dumps({{"core": blas_core()}}))
"""

TRAIN = """
import sys, json, torch
sys.path.insert(0, {root!r})
from pathlib import Path
from tests.learn.conftest import TINY, learnable_config
from learn.train import train
from simulate.generate import generate
from simulate.protocol import load_config
data = Path({data!r})
if not data.exists():
    generate(load_config(learnable_config(data.parent)), data, workers=1, progress=False)
train(data, Path({out!r}), TINY, progress=False)
print(json.dumps({{"capability": str(torch.backends.cpu.get_cpu_capability())}}))
"""


def run(code: str, env: dict) -> dict:
    base = {k: v for k, v in os.environ.items() if k not in PINS}
    done = subprocess.run([sys.executable, "-c", code], env={**base, **env, "OMP_NUM_THREADS": "1"},
                          capture_output=True, text=True, cwd=ROOT)
    if done.returncode:
        sys.exit(f"a run failed ({env}):\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def spectra_diff(a: Path, b: Path) -> tuple[bool, float]:
    import h5py
    import numpy as np

    with h5py.File(a) as fa, h5py.File(b) as fb:
        x, y = fa["spectra"][...], fb["spectra"][...]
    same = bool(np.array_equal(x, y, equal_nan=True))
    ok = np.isfinite(x) & np.isfinite(y)
    rel = float(np.max(np.abs(x[ok] - y[ok]) / np.maximum(np.abs(x[ok]), 1e-30))) if ok.any() else 0.0
    return same, rel


def weights_diff(a: Path, b: Path) -> tuple[bool, float]:
    import torch

    sa = torch.load(a / "model.pt", weights_only=True)["state_dict"]
    sb = torch.load(b / "model.pt", weights_only=True)["state_dict"]
    same = all(torch.equal(sa[k], sb[k]) for k in sa)
    return same, max(float((sa[k] - sb[k]).abs().max()) for k in sa if sa[k].is_floating_point())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "data" / "configs" / "realistic_union_intact.toml"))
    ap.add_argument("--samples", type=int, default=8)
    args = ap.parse_args()
    unset = {k: "" for k in PINS}  # an empty variable: the library's own choice on this CPU
    generation = {"pinned": {}, "unpinned (the CPU's choice)": unset,
                  "OpenBLAS SandyBridge (AVX, no FMA)": {"OPENBLAS_CORETYPE": "SandyBridge"},
                  "OpenBLAS Zen": {"OPENBLAS_CORETYPE": "Zen"},
                  "numpy's loops at their SSE4.2 baseline": {"NPY_DISABLE_CPU_FEATURES": "X86_V3 AVX2 FMA3"}}
    training = {"pinned": {}, "unpinned (the CPU's choice)": unset,
                "torch default kernels (no AVX)": {"ATEN_CPU_CAPABILITY": "default"},
                "oneDNN capped at SSE4.1": {"ONEDNN_MAX_CPU_ISA": "SSE41"},
                "MKL compatible branch (SSE2)": {"MKL_CBWR": "COMPATIBLE"},
                "MKL without its reproducible mode": {"MKL_CBWR": ""}}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        print(f"== dataset: {args.samples} samples of {Path(args.config).name}, spectra against the pinned run")
        for i, (name, env) in enumerate(generation.items()):
            out = tmp / f"g{i}.h5"
            got = run(GENERATE.format(root=str(ROOT), config=args.config, samples=args.samples, out=str(out)), env)
            same, rel = spectra_diff(tmp / "g0.h5", out)
            print(f"  {name:38s} OpenBLAS {got['core']:12s} {'identical' if same else 'differs'}"
                  f"  (largest relative difference {rel:.2e})")
        print("== model: the test suite's tiny model on its learnable set, weights against the pinned run")
        data = tmp / "learnable.h5"
        for i, (name, env) in enumerate(training.items()):
            out = tmp / f"t{i}"
            got = run(TRAIN.format(root=str(ROOT), data=str(data), out=str(out)), env)
            same, diff = weights_diff(tmp / "t0", out)
            print(f"  {name:38s} torch {got['capability']:8s} {'identical' if same else 'differs'}"
                  f"  (largest weight difference {diff:.2e})")


if __name__ == "__main__":
    main()
