"""The pinned numerical kernels (simulate/numerics.py): set before the libraries load, reported when
they are not in effect, and needed — another kernel family gives other bits on the same machine."""

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from simulate import numerics
from simulate.numerics import PINS, cpu_has_avx2, pin_kernels

ROOT = Path(__file__).resolve().parents[2]
needs_avx2 = pytest.mark.skipif(not cpu_has_avx2(), reason="the pins apply to x86-64 CPUs with AVX2 and FMA")


def fresh_python(code: str, **env) -> str:
    """stdout of ``code`` in a new interpreter whose environment has none of the pinned variables
    (unless given in ``env``), so what it shows is what crankcrack's import sets."""
    base = {k: v for k, v in os.environ.items() if k not in PINS}
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env={**base, **env}, capture_output=True,
                         text=True, timeout=120, check=True)
    return out.stdout.strip()


def test_cpu_flags_decide_whether_to_pin(tmp_path, monkeypatch):
    monkeypatch.setattr(platform, "machine", lambda: "x86_64")
    with_avx2 = tmp_path / "a"
    with_avx2.write_text("processor\t: 0\nflags\t\t: fpu sse2 avx avx2 fma bmi2\n")
    without = tmp_path / "b"
    without.write_text("processor\t: 0\nflags\t\t: fpu sse2 avx\n")
    assert cpu_has_avx2(str(with_avx2)) and not cpu_has_avx2(str(without))
    assert not cpu_has_avx2(str(tmp_path / "missing"))  # an unreadable CPU is not pinned
    monkeypatch.setattr(platform, "machine", lambda: "aarch64")
    assert not cpu_has_avx2(str(with_avx2))


def test_pin_sets_the_unset_variables_and_keeps_the_users(monkeypatch):
    monkeypatch.setattr(numerics, "cpu_has_avx2", lambda: True)
    env = {"MKL_CBWR": "", "OPENBLAS_CORETYPE": "SkylakeX"}
    added = pin_kernels(env)
    assert env["MKL_CBWR"] == "" and env["OPENBLAS_CORETYPE"] == "SkylakeX"  # the user's choice stands
    assert added == {k: v for k, v in PINS.items() if k not in ("MKL_CBWR", "OPENBLAS_CORETYPE")}
    assert all(env[k] == v for k, v in added.items())
    monkeypatch.setattr(numerics, "cpu_has_avx2", lambda: False)
    env = {}
    assert pin_kernels(env) == {} and env == {}  # an old or foreign CPU: nothing forced on it


@needs_avx2
def test_importing_crankcrack_first_runs_the_pinned_kernels():
    code = ("import learn.train, numpy, torch, json, os; "
            "from simulate.numerics import blas_core, numpy_loops, unpinned_kernels; "
            "print(json.dumps([blas_core(), str(torch.backends.cpu.get_cpu_capability()), numpy_loops(), "
            "unpinned_kernels(), {k: os.environ.get(k) for k in " + repr(list(PINS)) + "}]))")
    core, capability, loops, unpinned, env = json.loads(fresh_python(code))
    assert env == PINS
    assert core.lower() == PINS["OPENBLAS_CORETYPE"].lower()
    assert capability.lower() == PINS["ATEN_CPU_CAPABILITY"]
    assert not set(loops) & set(PINS["NPY_DISABLE_CPU_FEATURES"].split())  # no AVX-512 loops
    assert unpinned is None


@needs_avx2
def test_other_kernels_are_reported_and_give_other_bits():
    # The same product of two seeded 300 × 300 matrices with the pinned (Haswell: FMA) and the
    # SandyBridge (AVX, no FMA) kernels of numpy's OpenBLAS: other roundings, so other bits.
    code = ("import simulate, numpy as np, hashlib; from simulate.numerics import unpinned_kernels; "
            "r = np.random.default_rng(0); a, b = r.standard_normal((2, 300, 300)); "
            "print(hashlib.sha256((a @ b).tobytes()).hexdigest(), unpinned_kernels())")
    pinned, again = fresh_python(code), fresh_python(code)
    other = fresh_python(code, OPENBLAS_CORETYPE="SandyBridge")
    assert pinned == again and pinned.endswith(" None")
    assert other.split()[0] != pinned.split()[0]
    assert "not pinned" in other and "Sandybridge" in other


def test_numpy_disables_the_avx512_loops_under_its_own_names(monkeypatch):
    import importlib.metadata

    for version, name in (("2.4.6", "X86_V4"), ("2.10.0", "X86_V4"), ("2.3.5", "AVX512_SKX"), ("1.26.4", "AVX512F")):
        monkeypatch.setattr(importlib.metadata, "version", lambda _pkg, v=version: v)
        assert name in numerics._numpy_avx512_names().split(), version


def test_an_unpinned_worker_says_so_once(monkeypatch, capsys):
    from simulate import generate

    monkeypatch.setattr(generate, "_UNPINNED_SAID", False)
    monkeypatch.setattr(generate, "unpinned_kernels", lambda: "numerical kernels not pinned (a test)")
    generate._say_if_unpinned()
    generate._say_if_unpinned()
    err = capsys.readouterr().err
    assert err.count("warning: numerical kernels not pinned (a test)") == 1


def test_reuse_freed_memory_is_glibc_only_and_says_whether_it_acted(monkeypatch):
    """Off glibc (macOS, musl) mallopt is not glibc's, or absent: nothing is called, and False says so."""
    monkeypatch.setattr(platform, "libc_ver", lambda *a, **k: ("", ""))
    assert numerics.reuse_freed_memory() is False
    monkeypatch.setattr(platform, "system", lambda: "Darwin")
    monkeypatch.setattr(platform, "libc_ver", lambda *a, **k: ("glibc", "2.36"))
    assert numerics.reuse_freed_memory() is False


# The libraries that read a pin when they load (simulate/numerics.py's PINS), or load one that does.
_PINNED_LIBRARIES = {"numpy", "scipy", "h5py", "torch", "sklearn", "matplotlib", "numba", "threadpoolctl"}


def test_every_benchmark_pins_the_kernels_before_a_numerical_library_loads():
    # A benchmark is a script: nothing imports crankcrack for it, and isort's order (third-party
    # before first-party) loads numpy first, so on an AVX-512 machine its figures came from other
    # kernels than the CLI's (model_metrics.py did, 2026-12-24). Only what runs at module level,
    # in order, decides which comes first.
    import ast

    benchmarks = Path(__file__).resolve().parents[2] / "benchmarks"
    scripts = sorted(benchmarks.glob("*.py"))
    siblings = {p.stem for p in scripts}
    late = []
    for path in scripts:
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.Import):
                roots = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                roots = [node.module.split(".")[0]]
            else:
                continue
            if any(r in ("simulate", "learn") or r in siblings for r in roots):
                break
            if any(r in _PINNED_LIBRARIES for r in roots):
                late.append(f"{path.name}:{node.lineno} imports {roots[0]} before simulate or learn")
                break
    assert len(scripts) > 30 and not late, late
