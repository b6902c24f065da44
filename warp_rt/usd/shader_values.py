"""Where a UsdShade input's value comes from: an authored constant or the shader output feeding it.

``UsdShadeInput.GetValueProducingAttributes`` follows interface connections (a value on the material
prim, a NodeGraph input) to the attribute that produces the value: an output of another shader (a
texture, a primvar reader) or an attribute whose constant is the value. Every reader of shader
networks (materials, textures, primvars) asks through these two functions.
"""

from __future__ import annotations

from pxr import Usd, UsdShade


def _producer(shader: UsdShade.Shader, name: str) -> tuple[Usd.Attribute | None, bool]:
    """(the first value-producing attribute of input ``name`` or None, whether it is a shader output)."""
    inp = shader.GetInput(name)
    if not inp:
        return None, False
    producers = inp.GetValueProducingAttributes()
    if not producers:
        return None, False
    return producers[0], UsdShade.Utils.GetType(producers[0].GetName()) == UsdShade.AttributeType.Output


def constant_input(shader: UsdShade.Shader, name: str):
    """The constant value of input ``name`` (interface connections followed); None when it is unset,
    missing or fed by a shader output."""
    attr, is_output = _producer(shader, name)
    return None if attr is None or is_output else attr.Get()


def source_output(shader: UsdShade.Shader, name: str) -> Usd.Attribute | None:
    """The shader output feeding input ``name`` (interface connections followed), else None."""
    attr, is_output = _producer(shader, name)
    return attr if is_output else None
