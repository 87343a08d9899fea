"""Shapes: gmsh builders for devices and ducts, user meshes, and capsule surfaces.

This package never imports :mod:`capsort.solvers` or the application.
"""
