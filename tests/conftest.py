"""Every test process runs crankcrack's pinned kernels (simulate/numerics.py), as the console program
does: ``simulate`` is imported here, before any test module imports numpy or h5py. Without it, a
file run on its own (``pytest tests/simulate/test_generate.py``) loaded numpy's BLAS with the kernels
this CPU picks, and its tests that compare this process's bits with a spawned worker's (which imports
crankcrack first) failed there while the whole suite passed (tests/learn/conftest.py imported learn
first)."""

import atexit
import os
import shutil
import tempfile

from simulate.numerics import pin_kernels

pin_kernels()  # importing simulate has done it already; said here, where a reader looks

# crankcrack's cache (learn.baselines: `evaluate` keeps its fitted baselines there) is the session's
# own, so the tests neither read what the user's evaluations left nor leave anything in it.
os.environ["CRANKCRACK_CACHE"] = tempfile.mkdtemp(prefix="crankcrack-tests-cache-")
atexit.register(shutil.rmtree, os.environ["CRANKCRACK_CACHE"], ignore_errors=True)
