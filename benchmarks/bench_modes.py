"""Speed of model build + first 20 modes of the paper crankshaft, on one core.

Prints the time of crankcrack's path (TOML load → mesh → assembly → 20 modes) and, as the
baseline measured in the same run, the time of a full dense generalized eigensolution of the same
matrices (what a naive `scipy.linalg.eigh(K, M)` costs), with their ratio. Target: < 1 s.

    OMP_NUM_THREADS=1 python benchmarks/bench_modes.py
"""

import argparse
import os

# One core, as the issue asks; must be set before numpy loads its BLAS.
for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import time  # noqa: E402
from pathlib import Path  # noqa: E402

import simulate  # noqa: E402, F401  (first: pins the numerical kernels before numpy loads, as the CLI does)
import scipy.linalg as sla  # noqa: E402

from simulate.assembly import assemble  # noqa: E402
from simulate.crankshaft import load_crankshaft  # noqa: E402
from simulate.mesh import build_mesh  # noqa: E402
from simulate.modal import modal_analysis  # noqa: E402

PAPER = Path(__file__).resolve().parents[1] / "data" / "crankshafts" / "paper_4cyl.toml"


def best_of(fn, repeat=7):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), sorted(times)[len(times) // 2]


def crankcrack_path(supports):
    model = assemble(build_mesh(load_crankshaft(PAPER)), supports)
    return modal_analysis(model, 20)


def main():
    for supports in ("bearings", "free"):
        model = assemble(build_mesh(load_crankshaft(PAPER)), supports)
        k, m = model.stiffness.toarray(), model.mass.toarray()
        t_ours, med_ours = best_of(lambda: crankcrack_path(supports))
        t_base, med_base = best_of(lambda: sla.eigh(k, m))
        t_build, _ = best_of(lambda: assemble(build_mesh(load_crankshaft(PAPER)), supports))
        print(f"supports={supports:8s}  build+20 modes: best {t_ours * 1e3:7.1f} ms "
              f"(median {med_ours * 1e3:7.1f} ms; build alone {t_build * 1e3:6.1f} ms)   "
              f"baseline full dense eigh: {t_base * 1e3:7.1f} ms   ratio baseline/ours: "
              f"{t_base / t_ours:5.2f}   target < 1000 ms: {'PASS' if t_ours < 1.0 else 'FAIL'}")


if __name__ == "__main__":
    # no options: --help prints the docstring instead of starting the study
    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    main()
