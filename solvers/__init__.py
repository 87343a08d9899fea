"""Stokes numerics: FE operator, duct profiles, GGEM kernels, single-layer potential.

May import :mod:`capsort.geometry` types, never the application (:mod:`capsort`).
"""
