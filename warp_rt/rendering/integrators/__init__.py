"""Integrators: one module per light-transport method, each a ``trace`` function plus a Params struct.

The camera-kernel shell (``shell.py``) owns everything around a sample: the pixel
loop, the camera sample and primary ray, accumulation (sums, sample counts, the
variance AOV), the pixel-centre AOVs and progressive passes.  An integrator module
only defines ``SPEC = IntegratorSpec(...)`` and is registered here by its
``warp_rt.core.settings.Integrator`` value.

How to add an integrator: add an ``Integrator`` value, write ``integrators/<name>.py``
with a ``@wp.struct`` Params, a ``make_<name>_trace(features)`` factory returning a
``@wp.func`` with the signature of ``shell.TRACE_SIGNATURE`` and ``SPEC``, and add one
line to ``_MODULES`` below.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

from ...core.errors import SettingsError
from ...core.settings import Integrator


@dataclass(frozen=True)
class IntegratorSpec:
    """What an integrator gives the shell.

    Attributes:
        make_trace: Features -> ``@wp.func trace(scene, cam, params, ray, hit, cs, rec) -> wp.vec4``
            (rgb radiance, alpha = 1 when the camera ray hit something).
        params_type: the ``@wp.struct`` passed to every trace call.
        make_params: RenderSettings (validated) -> a filled ``params_type``.
        jitter_single_sample: jitter the pixel position even when the render takes one
            sample per pixel (path); otherwise one sample looks through the pixel centre.
        make_trace_resolved: optional, Features -> ``@wp.func trace_resolved(scene, cam, params, ray, hit, s, mat,
            cs, rec) -> wp.vec4``: ``trace`` of a primary hit the shell resolved (``s``: the hit's Surface from
            ``make_hit_surface(features.textures)``, ``mat``: its material; not read on a miss).  With it, a static
            kernel's shell resolves the pixel-centre hit once and writes the AOVs from the same Surface (raycast).
    """

    make_trace: Callable
    params_type: type
    make_params: Callable
    jitter_single_sample: bool = False
    make_trace_resolved: Callable | None = None


#: Integrator -> its module under warp_rt.rendering.integrators (imported on first use).
_MODULES: dict[Integrator, str] = {
    Integrator.RAYCAST: "raycast",
    Integrator.WHITTED: "whitted",
    Integrator.PATH: "path",
    Integrator.REFERENCE: "reference",
}


def registered() -> tuple[Integrator, ...]:
    """The integrators that have a module."""
    return tuple(_MODULES)


def integrator_spec(integrator: Integrator | str) -> IntegratorSpec:
    """The registered spec of an integrator (SettingsError naming --integrator when there is none)."""
    integrator = Integrator(integrator)
    if integrator not in _MODULES:
        raise SettingsError(f"--integrator {integrator.value} is not implemented yet")
    module = importlib.import_module(f"{__name__}.{_MODULES[integrator]}")
    return module.SPEC
