"""crankcrack's learning package: data pipeline → model → training → metrics → diagnosis."""

# Before numpy and torch load: the same kernels, and so the same weights, on every x86-64 CPU
# (simulate/numerics.py; importing simulate has done it already where it came first).
from simulate.numerics import pin_kernels as _pin_kernels

_pin_kernels()
