"""Light and shadow links read from the stage (UsdLux ``collection:lightLink`` / ``collection:shadowLink``).

The host half of light linking that needs pxr: which placed instances each light's
collections leave out.  The bitsets and the device side are in ``warp_rt.rendering.lights.linking``;
this module imports no Warp, so loading a stage never loads it (Dr.Jit's LLVM backend must
not share a process with Warp: tools/bench_path.py's Mitsuba workers load stages).
"""

from __future__ import annotations


def resolve_links(stage, lights: tuple, instance_paths: dict[int, tuple[str, int]], warnings) -> tuple:
    """Host (pxr): each light with its unlit / shadowless instance ids from its authored collections.

    Args:
        stage: the Usd.Stage the lights were read from.
        lights: the ``scene.Light`` tuple.
        instance_paths: instance_id -> (prim path, instance index or -1).
        warnings: the WarningLog (a collection that cannot be evaluated is reported, the
            light then links everything).
    """
    import dataclasses

    from pxr import Sdf, UsdLux

    out = []
    for light in lights:
        prim = stage.GetPrimAtPath(light.path)
        if not prim or not prim.IsValid():
            out.append(light)
            continue
        api = UsdLux.LightAPI(prim)
        left_out = {}
        for name, collection in (("lightLink", api.GetLightLinkCollectionAPI()),
                                 ("shadowLink", api.GetShadowLinkCollectionAPI())):
            if not _authored(collection):
                left_out[name] = frozenset()
                continue
            try:
                query = collection.ComputeMembershipQuery()
            except Exception as exc:  # noqa: BLE001 - pxr raises Tf errors of its own types
                warnings.add(f"light {name} collection could not be evaluated ({exc}; light links everything)",
                             light.path)
                left_out[name] = frozenset()
                continue
            left_out[name] = frozenset(iid for iid, (path, _) in instance_paths.items()
                                       if path and not query.IsPathIncluded(Sdf.Path(path)))
        out.append(dataclasses.replace(light, unlit_instances=left_out["lightLink"],
                                       shadowless_instances=left_out["shadowLink"]))
    return tuple(out)


def _authored(collection) -> bool:
    """A collection that changes anything: targets, includeRoot, expansion rule or a membership expression."""
    if collection.GetIncludesRel().GetTargets() or collection.GetExcludesRel().GetTargets():
        return True
    for attr in (collection.GetIncludeRootAttr(), collection.GetExpansionRuleAttr()):
        if attr and attr.HasAuthoredValue():
            return True
    get_expr = getattr(collection, "GetMembershipExpressionAttr", None)
    return bool(get_expr and get_expr() and get_expr().HasAuthoredValue())
