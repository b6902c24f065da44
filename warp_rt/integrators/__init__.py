"""Integrators: kernel factories per light-transport method (raycast; whitted and path to come)."""
