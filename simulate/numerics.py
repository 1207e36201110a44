"""The numerical kernels, pinned: the same bits on any x86-64 CPU with AVX2 and FMA.

numpy's own loops (sin, exp, sums), the BLAS and LAPACK under numpy and scipy (OpenBLAS) and the
kernels under torch (MKL, oneDNN, torch's own) pick their instructions at start-up from the CPU they
find: an AVX-512 machine runs other kernels than an AVX2 one, which round and add in another order,
and a dataset or a model made on one then differs in its last bits from the same command on the
other. On one machine a swap of kernels is enough to see it (`benchmarks/kernel_pins.py`): 8
samples of the acceptance protocol differ by up to 1.8e-5 (relative) in their float32 spectra with
OpenBLAS's SandyBridge kernels instead of its Haswell ones, by 4.1e-6 with numpy's loops at their
SSE4.2 baseline instead of AVX2; the test model of tests/learn ends with other weights with torch's
default kernels, oneDNN at SSE4.1 or MKL in another branch.

So crankcrack asks every library for its AVX2 kernels (the widest set every x86-64 CPU of the last
ten years has) before any of them loads: ``pin_kernels`` runs when ``simulate`` or ``learn`` is
imported. Each library reads its variable once, when it loads: a program that imported numpy or
torch before crankcrack keeps the kernels its CPU chose, and ``unpinned_kernels`` says so. A
variable the user has set is left as it is (``OPENBLAS_CORETYPE=SkylakeX`` for speed on an AVX-512
machine, at the price of other bits). OpenBLAS is also told its L2 size, since it blocks its
products by it, and MKL is put in its conditional-numerical-reproducibility mode (fixed cache
sizes, deterministic reductions): Intel promises equal results there on every Intel CPU with AVX2;
on AMD CPUs MKL runs its automatic branch in that mode, capped at AVX2. On a CPU without AVX2, or
where the CPU cannot be read (not Linux), nothing is pinned. Checked across two machine types for
a dataset (2026-12-24): the 5,000-sample 30 dB test set made on an AMD EPYC with AVX-512 has the
dataset hash an AVX2 machine gave it, where the libraries' own choice there (OpenBLAS SkylakeX)
changes its spectra; so has the 45k training file, and the acceptance model trained on it there
repeats its recorded figures to every printed digit (weights not compared bit for bit).
"""

from __future__ import annotations

import os
import platform
import sys


def _numpy_avx512_names() -> str:
    """numpy's names for its AVX-512 loops, read without importing numpy (its BLAS would load):
    the x86-64-v4 group and its extensions since numpy 2.4, the single features before."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        major, minor = (int(p) for p in version("numpy").split(".")[:2])
    except (PackageNotFoundError, ValueError):
        major, minor = 0, 0
    if (major, minor) >= (2, 4):
        return "X86_V4 AVX512_ICL AVX512_SPR"
    return "AVX512F AVX512CD AVX512_KNL AVX512_KNM AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL AVX512_SPR"


# Variable → value; each names the AVX2 kernel family of its library.
PINS = {
    "OPENBLAS_CORETYPE": "Haswell",  # numpy's and scipy's OpenBLAS (the whole simulation)
    # ... blocked as on a 512 KB L2 (the machines these results come from) whatever the CPU says: a
    # precaution, since OpenBLAS sizes its blocks by the L2 it reads, and has enlarged them for AMD
    # server CPUs even under a forced core type (upstream OpenMathLib/OpenBLAS#6027).
    "OPENBLAS_L2_SIZE": "512",
    "NPY_DISABLE_CPU_FEATURES": _numpy_avx512_names(),  # numpy's own loops (sin, exp, sums) at AVX2
    "MKL_ENABLE_INSTRUCTIONS": "AVX2",  # torch's BLAS: the widest instructions MKL may dispatch to
    "MKL_CBWR": "AVX2",  # ... and its reproducible mode (Intel's "conditional numerical reproducibility")
    "ATEN_CPU_CAPABILITY": "avx2",  # torch's own vectorised kernels
    "ONEDNN_MAX_CPU_ISA": "AVX2",  # torch's convolutions (oneDNN)
}
_X86 = {"x86_64", "amd64", "i686", "x86"}


def cpu_has_avx2(cpuinfo: str = "/proc/cpuinfo") -> bool:
    """Whether the CPU runs AVX2 + FMA kernels (read from the kernel's CPU flags; False if unknown)."""
    if platform.machine().lower() not in _X86:
        return False
    try:
        with open(cpuinfo, encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
                    return {"avx2", "fma"} <= flags
    except OSError:
        return False
    return False


def pin_kernels(environ=os.environ) -> dict[str, str]:
    """Set each variable of PINS the user has not set; returns those set now (none without AVX2)."""
    if not cpu_has_avx2():
        return {}
    added = {k: v for k, v in PINS.items() if k not in environ}
    environ.update(added)
    return added


def blas_core() -> str | None:
    """The kernel family numpy's BLAS runs (e.g. "Haswell"), or None where it cannot be told."""
    from threadpoolctl import threadpool_info

    for lib in threadpool_info():
        if lib.get("user_api") == "blas":
            return lib.get("architecture")
    return None


def numpy_loops() -> list[str]:
    """The SIMD families numpy's own loops dispatch to here, beyond its baseline (e.g. ["X86_V3"])."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # numpy < 2: the same names one level up
        try:
            from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__
        except ImportError:
            return []
    return [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]


def unpinned_kernels() -> str | None:
    """One line saying which loaded library runs kernels other than the pinned ones, or None."""
    if not cpu_has_avx2():
        return None
    found = []
    core = blas_core()
    if core is not None and core.lower() != PINS["OPENBLAS_CORETYPE"].lower():
        found.append(f"OpenBLAS runs {core} kernels")
    avx512 = [f for f in numpy_loops() if f in PINS["NPY_DISABLE_CPU_FEATURES"].split()]
    if avx512:
        found.append(f"numpy runs {'/'.join(avx512)} loops")
    if "torch" in sys.modules:
        capability = sys.modules["torch"].backends.cpu.get_cpu_capability()
        if capability.lower() != PINS["ATEN_CPU_CAPABILITY"]:
            found.append(f"torch runs {capability} kernels")
    if not found:
        return None
    return ("numerical kernels not pinned (" + "; ".join(found) + "): the results will not be "
            "bit-identical to the same command on another CPU (simulate/numerics.py)")


def numerics_report() -> dict:
    """The numerical libraries and kernels in use, for a file's provenance (plain strings)."""
    import numpy
    import scipy

    report = {"machine": platform.machine(), "numpy": str(numpy.__version__), "scipy": str(scipy.__version__),
              "blas_core": blas_core() or "", "numpy_loops": " ".join(numpy_loops()),
              "kernel_env": {k: os.environ.get(k, "") for k in PINS}}
    if "torch" in sys.modules:
        torch = sys.modules["torch"]
        report["torch"] = str(torch.__version__)  # a TorchVersion would not load with weights_only
        report["torch_cpu_capability"] = str(torch.backends.cpu.get_cpu_capability())
    return report


# glibc's malloc options (malloc.h): M_TRIM_THRESHOLD, M_MMAP_THRESHOLD.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD = 32 * 1024 * 1024  # glibc's largest (DEFAULT_MMAP_THRESHOLD_MAX on 64-bit)
TRIM_THRESHOLD = 1024 * 1024 * 1024


def reuse_freed_memory() -> bool:
    """Make glibc's malloc keep freed blocks of up to 32 MiB for reuse instead of handing them back
    to the kernel; returns whether it was set (False off glibc, where nothing is changed).

    A training step of the shipped network allocates and frees about twenty 15–20 MB tensors
    (batch 256 × 24–64 channels × 150–600 lines). glibc serves blocks that large with a fresh
    mmap and unmaps them on free, so every step page-faults ≈ 230 MB of new zeroed pages (58,000
    minor faults a step): a third of the step was the kernel's time. Kept in the heap, the same
    step runs 1.6–1.8× faster (benchmarks/bench_allocator.py). Only where memory comes from
    changes, not one arithmetic operation: the weights are the same bits (a test). The price: up to
    TRIM_THRESHOLD of freed memory stays with the process."""
    import ctypes
    import ctypes.util

    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        return bool(libc.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(libc.mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
    except (OSError, AttributeError):
        return False
