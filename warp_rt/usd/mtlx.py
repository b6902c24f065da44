""".mtlx files referenced from USD, read with the MaterialX Python package.

usd-core ships no MaterialX file-format plugin (``usdMtlx`` needs a MaterialX build),
so a stage that references, payloads or sublayers a ``.mtlx`` file cannot be opened
as is.  Before the stage is opened, :func:`prepare_mtlx_references` walks the layers
the root layer depends on; every ``.mtlx`` dependency is read with the ``MaterialX``
package (``pip install materialx``: a maintained parser, with the document model's
own validation) and translated into an anonymous USD layer laid out as usdMtlx lays
it out, so that the paths assets reference resolve the same way:

* ``/MaterialX/Materials/<material>``: a UsdShade.Material whose ``outputs:mtlx:surface``
  connects to a Shader child named after the surface shader's nodedef
  (``ND_standard_surface_surfaceshader``, ...), ``info:id`` the nodedef name.  Every
  authored shader input becomes a material interface input (the knobs a referencing
  layer overrides) that the shader input connects to.
* Node graphs the shader uses are copied under the material
  (``/MaterialX/Materials/<material>/<nodegraph>``) and listed in
  ``/MaterialX/NodeGraphs/<nodegraph>``; loose nodes of the document that a shader
  reads are created under the material too.
* ``filename`` inputs become absolute asset paths (``fileprefix`` applied; when that
  file does not exist, the value without the prefix, as usdMtlx reads it), with the
  MaterialX colour space as ``colorSpace`` metadata.

The dependency in the referencing layer is then retargeted to the translated layer
(``Sdf.Layer.UpdateCompositionAssetDependency``, in memory only; files on disk are
never written).  The layers are held by the returned list and by the stage.

A ``.mtlx`` file that is missing or cannot be parsed is dropped from the references
that name it, with one warning "MaterialX file cannot be read (reference dropped):
<file> (<why>)"; prims bound to its materials get the default material.  Without the
``MaterialX`` package the same warning says so.
"""

from __future__ import annotations

import os

from pxr import Gf, Sdf, Usd, UsdShade

from ..core.scene import WarningLog

#: Most layers followed from the root when looking for .mtlx dependencies.
MAX_LAYERS = 4096

#: MaterialX type -> Sdf value type.
_TYPES = {
    "float": Sdf.ValueTypeNames.Float, "integer": Sdf.ValueTypeNames.Int, "boolean": Sdf.ValueTypeNames.Bool,
    "color3": Sdf.ValueTypeNames.Color3f, "color4": Sdf.ValueTypeNames.Color4f,
    "vector2": Sdf.ValueTypeNames.Float2, "vector3": Sdf.ValueTypeNames.Float3,
    "vector4": Sdf.ValueTypeNames.Float4, "string": Sdf.ValueTypeNames.String,
    "filename": Sdf.ValueTypeNames.Asset, "surfaceshader": Sdf.ValueTypeNames.Token,
    "displacementshader": Sdf.ValueTypeNames.Token, "volumeshader": Sdf.ValueTypeNames.Token,
    "material": Sdf.ValueTypeNames.Token,
}

_GF = {"color3": Gf.Vec3f, "vector3": Gf.Vec3f, "color4": Gf.Vec4f, "vector4": Gf.Vec4f, "vector2": Gf.Vec2f}


class MtlxError(ValueError):
    """A .mtlx file that cannot be read (its message is the one-line reason)."""


def is_mtlx(asset_path: str) -> bool:
    return asset_path.lower().split(":SDF_FORMAT_ARGS:")[0].endswith(".mtlx")


# ---------------------------------------------------------------------------
# Reading a document
# ---------------------------------------------------------------------------


def read_document(path: str):
    """Parse a .mtlx file with MaterialX; MtlxError on a missing package, file or malformed XML."""
    try:
        import MaterialX as mx
    except ImportError:
        raise MtlxError("the MaterialX Python package is not installed (pip install materialx)") from None
    if not os.path.isfile(path):
        raise MtlxError("no such file")
    doc = mx.createDocument()
    try:
        mx.readFromXmlFile(doc, path)
    except Exception as exc:  # MaterialX raises its own exception types (ExceptionParseError, ...)
        text = str(exc).strip().splitlines()
        raise MtlxError(text[0] if text else type(exc).__name__) from None
    return doc


def _value(inp):
    """Python value of a MaterialX input in the Sdf type it becomes (None when unset or unparsable)."""
    try:
        value = inp.getValue()
    except Exception:
        return None
    if value is None:
        return None
    t = inp.getType()
    if t in _GF:
        items = value.asTuple() if hasattr(value, "asTuple") else tuple(value)
        return _GF[t](*[float(x) for x in items])
    if t == "float":
        return float(value)
    if t == "integer":
        return int(value)
    if t == "boolean":
        return bool(value)
    if t in ("string",):
        return str(value)
    return None


def _file_value(inp, mtlx_dir: str) -> Sdf.AssetPath:
    """Absolute asset path of a filename input (fileprefix applied, else as written)."""
    raw = inp.getValueString()
    try:
        resolved = inp.getResolvedValueString()
    except Exception:
        resolved = raw
    for candidate in (resolved, raw):
        if not candidate:
            continue
        full = candidate if os.path.isabs(candidate) else os.path.normpath(os.path.join(mtlx_dir, candidate))
        if os.path.exists(full):
            return Sdf.AssetPath(full)
    fallback = raw or resolved
    return Sdf.AssetPath(os.path.normpath(os.path.join(mtlx_dir, fallback)) if fallback else "")


def _node_id(node) -> str:
    """The nodedef name: authored ``nodedef``, else ND_<category>_<type> (the standard library's naming)."""
    nodedef = node.getNodeDefString() if hasattr(node, "getNodeDefString") else ""
    return nodedef or f"ND_{node.getCategory()}_{node.getType()}"


def _prim_name(name: str) -> str:
    return Sdf.Path.MakeValidIdentifier(name) if hasattr(Sdf.Path, "MakeValidIdentifier") else name


class _Translator:
    """One document -> one anonymous layer (see module docstring)."""

    def __init__(self, doc, mtlx_path: str) -> None:
        self.doc = doc
        self.dir = os.path.dirname(os.path.abspath(mtlx_path))
        self.layer = Sdf.Layer.CreateAnonymous(os.path.basename(mtlx_path) + ".usda")
        self.stage = Usd.Stage.Open(self.layer)
        self._loose_parent = Sdf.Path("/MaterialX/NodeGraphs")  # where loose nodes and nested graphs go

    def run(self) -> Sdf.Layer:
        self.stage.DefinePrim("/MaterialX", "Scope")
        self.stage.DefinePrim("/MaterialX/Materials")
        self.stage.DefinePrim("/MaterialX/NodeGraphs")
        for ng in self.doc.getNodeGraphs():
            if ng.hasNodeDefString() if hasattr(ng, "hasNodeDefString") else False:
                continue  # a nodedef implementation, not content
            self._nodegraph(ng, Sdf.Path("/MaterialX/NodeGraphs"))
        for mat in self.doc.getMaterialNodes():
            self._material(mat)
        return self.layer

    # -- pieces -------------------------------------------------------------

    def _set_input(self, shader, inp, graph_path: Sdf.Path | None, graph_prim=None) -> None:
        """Create ``inp`` on a USD shader: a value, or a connection (node / nodegraph / interface)."""
        t = inp.getType()
        vtype = _TYPES.get(t, Sdf.ValueTypeNames.Token)
        usd_in = shader.CreateInput(_prim_name(inp.getName()), vtype)
        nodename = inp.getNodeName()
        ngname = inp.getNodeGraphString() if hasattr(inp, "getNodeGraphString") else ""
        iface = inp.getInterfaceName()
        output = inp.getOutputString()
        if iface and graph_prim is not None:
            g_in = graph_prim.GetInput(_prim_name(iface))
            if g_in:
                usd_in.ConnectToSource(g_in)
            return
        if nodename:
            base = graph_path if graph_path is not None else self._loose_parent
            src = base.AppendChild(_prim_name(nodename))
            if graph_path is None:
                node = self.doc.getNode(nodename)
                if node is not None:
                    self._node(node, base, None)
            usd_in.GetAttr().AddConnection(src.AppendProperty(f"outputs:{_prim_name(output or 'out')}"))
            return
        if ngname:
            ng = self.doc.getNodeGraph(ngname)
            if ng is not None:
                parent = self._loose_parent
                ng_path = parent.AppendChild(_prim_name(ngname))
                if not self.stage.GetPrimAtPath(ng_path):
                    self._nodegraph(ng, parent)
                out_name = output or (ng.getOutputs()[0].getName() if ng.getOutputs() else "out")
                usd_in.GetAttr().AddConnection(ng_path.AppendProperty(f"outputs:{_prim_name(out_name)}"))
            return
        if t == "filename":
            usd_in.Set(_file_value(inp, self.dir))
            cs = inp.getActiveColorSpace()
            if cs:
                usd_in.GetAttr().SetColorSpace(cs)
            return
        value = _value(inp)
        if value is not None:
            usd_in.Set(value)

    def _node(self, node, parent: Sdf.Path, graph_prim) -> UsdShade.Shader:
        path = parent.AppendChild(_prim_name(node.getName()))
        existing = self.stage.GetPrimAtPath(path)
        if existing:
            return UsdShade.Shader(existing)
        shader = UsdShade.Shader.Define(self.stage, path)
        shader.CreateIdAttr(_node_id(node))
        outputs = node.getOutputs() if hasattr(node, "getOutputs") else []
        if outputs:
            for o in outputs:
                shader.CreateOutput(_prim_name(o.getName()), _TYPES.get(o.getType(), Sdf.ValueTypeNames.Token))
        else:
            shader.CreateOutput("out", _TYPES.get(node.getType(), Sdf.ValueTypeNames.Token))
        for inp in node.getInputs():
            self._set_input(shader, inp, parent if graph_prim is not None else None, graph_prim)
        return shader

    def _nodegraph(self, ng, parent: Sdf.Path) -> None:
        path = parent.AppendChild(_prim_name(ng.getName()))
        graph = UsdShade.NodeGraph.Define(self.stage, path)
        for inp in ng.getInputs():
            g_in = graph.CreateInput(_prim_name(inp.getName()), _TYPES.get(inp.getType(), Sdf.ValueTypeNames.Token))
            value = _file_value(inp, self.dir) if inp.getType() == "filename" else _value(inp)
            if value is not None:
                g_in.Set(value)
        for node in ng.getNodes():
            self._node(node, path, graph)
        for out in ng.getOutputs():
            g_out = graph.CreateOutput(_prim_name(out.getName()), _TYPES.get(out.getType(), Sdf.ValueTypeNames.Token))
            if out.getNodeName():
                src_out = out.getOutputString() or "out"
                g_out.GetAttr().AddConnection(path.AppendChild(_prim_name(out.getNodeName())).AppendProperty(
                    f"outputs:{_prim_name(src_out)}"))

    def _material(self, mat) -> None:
        mat_path = Sdf.Path("/MaterialX/Materials").AppendChild(_prim_name(mat.getName()))
        material = UsdShade.Material.Define(self.stage, mat_path)
        self._loose_parent = mat_path
        inp = mat.getInput("surfaceshader")
        shader_node = None
        if inp is not None and inp.getNodeName():
            shader_node = self.doc.getNode(inp.getNodeName())
        if shader_node is None:
            return
        node_id = _node_id(shader_node)
        shader = UsdShade.Shader.Define(self.stage, mat_path.AppendChild(_prim_name(node_id)))
        shader.CreateIdAttr(node_id)
        surface = shader.CreateOutput("surface", Sdf.ValueTypeNames.Token)
        material.CreateSurfaceOutput("mtlx").ConnectToSource(surface)
        for sin in shader_node.getInputs():
            has_value = not (sin.getNodeName() or sin.getInterfaceName()
                             or (sin.getNodeGraphString() if hasattr(sin, "getNodeGraphString") else ""))
            if has_value and sin.getType() != "filename" and _value(sin) is not None:
                # authored constants live on the material's interface, as usdMtlx writes them
                vtype = _TYPES.get(sin.getType(), Sdf.ValueTypeNames.Token)
                m_in = material.CreateInput(_prim_name(sin.getName()), vtype)
                m_in.Set(_value(sin))
                shader.CreateInput(_prim_name(sin.getName()), vtype).ConnectToSource(m_in)
            else:
                self._set_input(shader, sin, None)


def mtlx_to_layer(path: str) -> Sdf.Layer:
    """Translate one .mtlx file into an anonymous USD layer (see module docstring); MtlxError on failure."""
    doc = read_document(path)
    try:
        return _Translator(doc, path).run()
    except MtlxError:
        raise
    except Exception as exc:  # a document MaterialX parsed but whose content makes no USD
        raise MtlxError(f"cannot translate: {str(exc).strip().splitlines()[0] if str(exc).strip() else exc!r}") \
            from None


# ---------------------------------------------------------------------------
# Retargeting references before the stage opens
# ---------------------------------------------------------------------------


def prepare_mtlx_references(root_path: str, warnings: WarningLog) -> list[Sdf.Layer]:
    """Retarget every .mtlx reference/payload/sublayer below ``root_path`` to a translated layer.

    Returns the layers to keep alive while the stage is opened (the edited USD layers
    and the translations).  Layers that cannot be opened here are left alone: opening
    the stage reports them as it always does.
    """
    keep: list[Sdf.Layer] = []
    if not os.path.isfile(root_path):
        return keep  # open_stage reports it
    from .stage import captured_stderr

    with captured_stderr():  # what cannot be opened here is reported by open_stage
        try:
            root = Sdf.Layer.FindOrOpen(root_path)
        except Exception:
            return keep
        if root is None:
            return keep
        return _retarget(root, warnings, keep)


def _retarget(root: Sdf.Layer, warnings: WarningLog, keep: list[Sdf.Layer]) -> list[Sdf.Layer]:
    translated: dict[str, Sdf.Layer | None] = {}
    todo, seen = [root], set()
    while todo and len(seen) < MAX_LAYERS:
        layer = todo.pop()
        if layer.identifier in seen:
            continue
        seen.add(layer.identifier)
        keep.append(layer)
        for dep in list(layer.GetCompositionAssetDependencies()):
            if not dep:
                continue
            absolute = layer.ComputeAbsolutePath(dep)
            if is_mtlx(dep):
                key = os.path.abspath(absolute.split(":SDF_FORMAT_ARGS:")[0]) if absolute else dep
                if key not in translated:
                    try:
                        translated[key] = mtlx_to_layer(key)
                    except MtlxError as err:
                        translated[key] = None
                        warnings.add(f"MaterialX file cannot be read (reference dropped): {dep} ({err})",
                                     layer.identifier)
                target = translated[key]
                layer.UpdateCompositionAssetDependency(dep, target.identifier if target is not None else "")
                if target is not None:
                    keep.append(target)
                continue
            try:
                sub = Sdf.Layer.FindOrOpen(absolute) if absolute else None
            except Exception:
                sub = None
            if sub is not None:
                todo.append(sub)
    return keep
