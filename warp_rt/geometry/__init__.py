"""Numpy geometry, no pxr: subdivision surfaces, polygon triangulation, meshes of implicit shapes."""
