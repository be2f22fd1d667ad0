"""Pure numpy/scipy solvers for procedural flail strikes; no Blender import anywhere in this package."""
