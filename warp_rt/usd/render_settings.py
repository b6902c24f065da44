"""Image resolution (and conform policy) from the stage's ``UsdRender.Settings`` prim.

Which prim: the stage metadata ``renderSettingsPrimPath`` when authored (it must
name a RenderSettings prim), else the first ``RenderSettings`` prim in traversal
order.  A stage with no RenderSettings prim has no resolution (None).

The ``resolution`` attribute is read with USD value resolution: a RenderSettings
prim that does not author it has the schema fallback, (2048, 1080).
"""

from __future__ import annotations

from pxr import Usd, UsdRender

from ..core.errors import StageError


def find_render_settings(stage: Usd.Stage) -> UsdRender.Settings | None:
    """The stage's render settings prim, or None.

    Raises:
        StageError: ``renderSettingsPrimPath`` names a missing or non-RenderSettings prim.
    """
    if stage.HasAuthoredMetadata("renderSettingsPrimPath"):
        meta = str(stage.GetMetadata("renderSettingsPrimPath"))
        if meta:
            settings = UsdRender.Settings.GetStageRenderSettings(stage)
            if not settings or not settings.GetPrim().IsA(UsdRender.Settings):
                raise StageError(f"renderSettingsPrimPath {meta!r} does not name a RenderSettings prim")
            return settings
    for prim in stage.Traverse():
        if prim.IsA(UsdRender.Settings):
            return UsdRender.Settings(prim)
    return None


def read_render_resolution(stage: Usd.Stage) -> tuple[int, int] | None:
    """(width, height) in pixels from the stage's RenderSettings, or None without one.

    Raises:
        StageError: a non-positive resolution (names the prim).
    """
    settings = find_render_settings(stage)
    if settings is None:
        return None
    value = settings.GetResolutionAttr().Get()
    if value is None:
        return None
    width, height = int(value[0]), int(value[1])
    if width <= 0 or height <= 0:
        raise StageError(f"{settings.GetPath()}: resolution must be positive, got ({width}, {height})")
    return width, height


def read_conform_policy(stage: Usd.Stage) -> str:
    """The RenderSettings ``aspectRatioConformPolicy`` token ("expandAperture" without settings)."""
    settings = find_render_settings(stage)
    if settings is None:
        return "expandAperture"
    return str(settings.GetAspectRatioConformPolicyAttr().Get())
