"""Lens effects: distortion, chromatic aberration, vignetting, and the one resampling warp.

Physics modules (distortion, chromatic, vignetting) are pure float64 numpy (their kernels also run
on Dr.Jit arrays); :mod:`lenssim.lens.warp` imports drjit lazily, inside its functions.
"""
