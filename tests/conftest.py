"""Every test process runs crankcrack's pinned kernels (simulate/numerics.py), as the console program
does: ``simulate`` is imported here, before any test module imports numpy or h5py. Without it, a
file run on its own (``pytest tests/simulate/test_generate.py``) loaded numpy's BLAS with the kernels
this CPU picks, and its tests that compare this process's bits with a spawned worker's (which imports
crankcrack first) failed there while the whole suite passed (tests/learn/conftest.py imported learn
first)."""

from simulate.numerics import pin_kernels

pin_kernels()  # importing simulate has done it already; said here, where a reader looks
