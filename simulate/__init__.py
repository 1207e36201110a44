"""crankcrack's physics package: section properties → elements → assembly → analyses → spectra → datasets."""

# Before numpy or torch loads anywhere in the package: the same kernels, and so the same bits, on
# every x86-64 CPU (simulate/numerics.py).
from .numerics import pin_kernels as _pin_kernels

_pin_kernels()
