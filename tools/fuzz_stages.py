#!/usr/bin/env python
"""Fuzz warp_rt with random USD stages: no crash, no hang, no NaN, only WarpRtError for bad input.

Usage::

    python tools/fuzz_stages.py --minutes 10            # findings go to out/fuzz/ (git-ignored)
    python tools/fuzz_stages.py --minutes 1 --out DIR --seed 3
    python tools/fuzz_stages.py --replay out/fuzz/001.json   # re-run a finding in this process

Hypothesis generates a plain, JSON-serialisable description of a stage (meshes with
random and degenerate topology, implicit shapes, transforms with huge, tiny, zero,
negative and sheared scales, UsdPreviewSurface materials (and the same values as
OmniPBR, OmniGlass and MaterialX standard_surface shaders) with values at and beyond
their limits, every UsdLux light kind, cameras), sometimes with a deliberate mistake
(NaN in points or transforms, out-of-range indices, negative sizes, attributes of the
wrong type).  pxr writes it to a .usda; a worker process loads it with
``warp_rt.load_stage`` and renders a tiny image with each integrator.

A case fails (a *finding*, written to ``--out`` as ``<n>.json`` + ``<n>.usda``) when:

* load or render raises anything but a ``WarpRtError``, or a WarpRtError whose message
  is not one line;
* a stage with a deliberate mistake that must be refused (NaN/Inf points or
  transforms, out-of-range indices) loads without error;
* any output (beauty, float AOVs) holds NaN, or Inf where it must be finite
  (distances are +inf exactly where nothing is hit), or the beauty is negative;
* a Python warning (numpy, Warp, pxr) is raised while loading or rendering: the user
  would see it raw (issue 19);
* a case drawn with ``oversize`` (one in ten) is not refused with a one-line
  ``ResourceError`` when asked for a 300000 x 300000 image;
* the dataset annotations of the raycast film (``warp_rt.datasets.annotations``) raise,
  or give boxes outside the image, a tight box outside its loose box, a visible
  fraction outside [0, 1] or a non-finite 3D box;
* the lidar scan (``check_lidar``: a small lidar at the origin with divergence and dual returns) gives
  non-finite points, negative intensity, ranges beyond its maximum, or a cloud that depends on threads,
  or its sub-ray hits grouped into echoes unlike the per-beam reference (tests/lidar_returns_reference.py),
  or an ideal-beam lidar's column packets give another cloud than one beam a thread;
* the MCAP recording of the raycast film and a lidar scan (``check_recording``, warp_rt.io), decoded
  with rosbags, does not give back the cloud's bytes, the image's pixels or camera.json's K;
* a live scene (``check_live``: random env counts, the first object moved by huge, tiny, mirrored,
  singular, NaN or beyond-float32 transforms) raises anything but a one-line SettingsError, changes a
  scan on a refused move, lets one env see another's move, or gives an env a scan unlike a one-env
  live scene with the same pose (or unlike itself with 2 threads), or a camera that, after a move, captures
  unlike a new camera (what a live camera keeps from step to step: live.capture.CaptureCache);
* with ``--radar``, the radar scan (``check_radar``: a small FMCW radar at the origin, forward and
  backward) gives non-finite detections or ADC samples, ranges or velocities outside its limits, or
  results that depend on threads;
* a scene flattened into one world-space BVH (``SceneData.geom.flat_mesh``) answers random rays
  differently from the two-level traversal (``check_flat_traversal``: hit or miss on more than 1%
  of the rays, or t off by more than 1e-3 relative on more than 1% of the common hits);
* a scene traced through its wide BVH (``SceneData.geom.wide_on``) gives another t than ``wp.mesh_query_ray``
  on any ray (``check_wide_traversal``, bit for bit; the per-object wide BVHs too, through a two-level upload);
* a scene whose Features leave ``specular`` off (every material F0 = 0, no clearcoat) renders another path
  image, bit for bit, than with ``specular`` forced on (``check_lambert_lobes``: bsdf.opaque's Lambert-only
  lobes take the specular terms as the constants they equal there);
* a raycast film rendered in 2x2 pixel tiles traced as packets (``check_packet_tiles``) differs from the
  one-pixel-per-thread render in hit or miss on any pixel, or in any array on more than 1% of the pixels (ties);
* a live scene with random transforms, every prototype its own wide BVH, captures depth in 2x2 packet tiles
  through the top level (``check_live_packets``) unlike one ray per thread: distances on any pixel (bit for bit),
  other AOVs on more than 1% of the pixels (ties);
* the worker dies (a crash in native code) or a case runs past ``--case-timeout``
  (a hang); the worker is then restarted.

The worker lives across cases so Warp's kernels compile once per feature set; the
per-case timeout is generous because the first render of a new feature set compiles
a kernel (seconds to a minute on a small machine).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import tempfile
import time
import traceback
import warnings
from pathlib import Path

import harness

REPO_ROOT = harness.ROOT

#: Image size of every fuzz render [px]: large enough for several objects, tiny to stay fast.
RENDER_WIDTH, RENDER_HEIGHT = 8, 6
#: Most samples per pixel (two exercise the sample loop and jitter) and the default path depth;
#: each case draws its own spp, depth, Fresnel mode, sampler and shadow switch.
RENDER_SPP = 2
RENDER_MAX_DEPTH = 4
INTEGRATORS = ("raycast", "whitted", "path", "reference")
#: The fuzz lidar (warp_rt.sensors.lidar): a few beams all around the origin, every sub-ray path exercised.
LIDAR_ELEVATIONS = [-60.0, -20.0, 0.0, 20.0, 60.0]
LIDAR_COLUMNS = 24
#: A case (load + three renders) taking longer than this is a hang [s].  Compiling a new
#: kernel variant costs up to ~60 s on a loaded two-core machine, so this has headroom.
DEFAULT_CASE_TIMEOUT = 240.0
#: Examples per hypothesis run; runs repeat with fresh seeds until the time is up.
EXAMPLES_PER_RUN = 20


# ---------------------------------------------------------------------------
# Stage descriptions (hypothesis strategies)
# ---------------------------------------------------------------------------


def strategies():
    """Build the hypothesis strategies (imported lazily so the worker does not need hypothesis)."""
    from hypothesis import strategies as st

    finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False, width=32)
    extreme = st.sampled_from([0.0, 1e-30, 1e-7, -1e-7, 1e-4, 1e4, 1e6, -1e6, 1e7, 3.0e38, -3.0e38])
    bad_float = st.sampled_from([math.nan, math.inf, -math.inf])
    coord = st.one_of(finite, finite, finite, extreme)
    vec3 = st.tuples(coord, coord, coord)
    size = st.one_of(st.floats(0.0, 5.0, allow_nan=False), st.sampled_from([0.0, 1e-6, 1e-3, 1e3, 1e6]))

    @st.composite
    def xform(draw):
        kind = draw(st.sampled_from(["none", "trs", "trs", "matrix"]))
        if kind == "none":
            return {"kind": "none"}
        if kind == "matrix":
            m = [[draw(st.one_of(finite, st.sampled_from([0.0, 1e6, 1e-6]))) for _ in range(4)] for _ in range(3)]
            m.append([0.0, 0.0, 0.0, 1.0])
            return {"kind": "matrix", "m": m}
        scale_choice = st.one_of(
            st.just((1.0, 1.0, 1.0)),
            st.floats(0.01, 10.0).map(lambda s: (s, s, s)),
            st.tuples(*[st.sampled_from([1.0, -1.0, 0.0, 1e-6, 1e6, 2.0, 0.5])] * 3),
        )
        return {
            "kind": "trs",
            "t": draw(st.one_of(st.tuples(finite, finite, finite), vec3)),
            "r": draw(st.tuples(*[st.floats(-360.0, 360.0)] * 3)),
            "s": draw(scale_choice),
        }

    @st.composite
    def mesh(draw):
        n = draw(st.integers(1, 10))
        points = [draw(vec3) for _ in range(n)]
        if n > 1 and draw(st.booleans()):
            points[-1] = points[0]  # a duplicated vertex
        faces = draw(st.lists(st.one_of(st.sampled_from([3, 3, 4]), st.integers(0, 6)), min_size=1, max_size=6))
        indices = [draw(st.integers(0, n - 1)) for _ in range(sum(faces))]
        spec = {
            "type": "Mesh",
            "points": points,
            "counts": faces,
            "indices": indices,
            "double_sided": draw(st.booleans()),
            "left_handed": draw(st.booleans()),
            "normals": None,
        }
        if draw(st.booleans()):
            spec["normals"] = [draw(st.one_of(vec3, st.just((0.0, 0.0, 0.0)))) for _ in range(n)]
        # subdivision surfaces: scheme, boundary rule, creases/corners (sometimes out of range or negative), holes
        spec["scheme"] = draw(st.sampled_from(["none", "none", "catmullClark", "loop", "bilinear"]))
        if spec["scheme"] != "none":
            spec["boundary"] = draw(st.sampled_from(["none", "edgeOnly", "edgeAndCorner"]))
            sharp = st.one_of(st.floats(0.0, 12.0), st.just(-1.0), st.just(float("inf")))
            k = draw(st.integers(0, 4))
            spec["crease_indices"] = [draw(st.integers(0, n)) for _ in range(k)]
            spec["crease_lengths"] = [k] if k else []
            spec["crease_sharpnesses"] = [draw(sharp)] if k else []
            spec["corner_indices"] = draw(st.lists(st.integers(0, n), max_size=2))
            spec["corner_sharpnesses"] = [draw(sharp) for _ in spec["corner_indices"]]
            spec["holes"] = draw(st.lists(st.integers(0, len(faces)), max_size=2))
        # displayColor of any interpolation, with a count that may not fit (refined with a subdivision surface)
        if draw(st.booleans()):
            spec["color_interpolation"] = draw(st.sampled_from(["vertex", "varying", "uniform", "faceVarying"]))
            spec["color_count"] = draw(st.integers(0, sum(faces) + 1))
        return spec

    @st.composite
    def implicit(draw):
        kind = draw(st.sampled_from(["Sphere", "Cylinder", "Cube", "Cone", "Capsule", "Plane"]))
        spec = {"type": kind, "axis": draw(st.sampled_from("XYZ")), "double_sided": draw(st.booleans())}
        if kind == "Sphere":
            spec["radius"] = draw(size)
        elif kind == "Cube":
            spec["size"] = draw(size)
        elif kind == "Plane":
            spec["width"], spec["length"] = draw(size), draw(size)
        else:
            spec["radius"], spec["height"] = draw(size), draw(size)
        return spec

    unit = st.one_of(st.floats(0.0, 1.0), st.sampled_from([0.0, 1.0, -0.5, 2.0]))
    colour = st.tuples(unit, unit, unit)

    @st.composite
    def material(draw):
        emissive = draw(st.one_of(st.just((0.0, 0.0, 0.0)), colour,
                                  st.sampled_from([(1e6, 1e6, 1e6), (1e-6, 0.0, 0.0)])))
        return {
            "diffuseColor": draw(colour),
            "emissiveColor": emissive,
            "metallic": draw(unit),
            "roughness": draw(unit),
            "opacity": draw(unit),
            "ior": draw(st.one_of(st.floats(1.0, 3.0), st.sampled_from([0.0, 0.5, 1.0, 1.0001, 10.0, 100.0]))),
            "useSpecularWorkflow": draw(st.sampled_from([0, 0, 1])),
            "specularColor": draw(colour),
            "clearcoat": draw(unit),
            "model": draw(st.sampled_from(["UsdPreviewSurface", "UsdPreviewSurface", "OmniPBR", "standard_surface",
                                           "OmniGlass"])),
        }

    @st.composite
    def light(draw):
        kind = draw(st.sampled_from(["SphereLight", "RectLight", "DiskLight", "DistantLight", "DomeLight",
                                     "CylinderLight"]))
        spec = {
            "type": kind,
            "intensity": draw(st.one_of(st.floats(0.0, 100.0), st.sampled_from([0.0, 1e6, -1.0]))),
            "exposure": draw(st.sampled_from([0.0, 0.0, 2.0, -10.0, 30.0])),
            "normalize": draw(st.booleans()),
            "color": draw(colour),
            "xform": draw(xform()),
        }
        if kind == "SphereLight":
            spec["radius"] = draw(size)
            spec["treatAsPoint"] = draw(st.booleans())
        elif kind == "RectLight":
            spec["width"], spec["height"] = draw(size), draw(size)
        elif kind == "DiskLight":
            spec["radius"] = draw(size)
        elif kind == "DistantLight":
            spec["angle"] = draw(st.one_of(st.floats(0.0, 180.0), st.sampled_from([0.0, 0.53, 90.0, 180.0, 359.0])))
        elif kind == "CylinderLight":
            spec["radius"], spec["length"] = draw(size), draw(size)
            spec["treatAsLine"] = draw(st.booleans())  # a line light (warp_rt.rendering.lights.line)
        elif kind == "DomeLight" and draw(st.booleans()):  # PortalLights guiding the dome (lights.dome)
            spec["portals"] = draw(st.lists(st.fixed_dictionaries({"width": size, "height": size, "xform": xform()}),
                                            min_size=0, max_size=2))
        if kind != "DomeLight" and draw(st.booleans()):  # light / shadow linking (warp_rt.rendering.lights.linking)
            spec["links"] = {
                "lightLink": draw(st.lists(st.integers(0, 3), max_size=2)),
                "shadowLink": draw(st.lists(st.integers(0, 3), max_size=2)),
                "includeRoot": draw(st.booleans()),
            }
        if kind != "DomeLight" and draw(st.booleans()):  # UsdLux ShapingAPI (warp_rt.rendering.lights.shaping)
            spec["shaping"] = {
                "cone:angle": draw(st.one_of(st.floats(0.0, 200.0), st.sampled_from([0.0, 1e-6, 90.0, 180.0]))),
                "cone:softness": draw(st.one_of(st.floats(0.0, 1.0), st.sampled_from([-1.0, 0.0, 1.0, 5.0]))),
                "focus": draw(st.one_of(st.floats(0.0, 50.0), st.sampled_from([-1.0, 0.0, 1e30]))),
                "focusTint": draw(colour),
            }
        return spec

    @st.composite
    def camera(draw):
        return {
            "xform": draw(xform()),
            "projection": draw(st.sampled_from(["perspective", "perspective", "orthographic"])),
            "focalLength": draw(st.one_of(st.floats(1.0, 200.0), st.sampled_from([1e-3, 1e4]))),
            "horizontalAperture": draw(st.one_of(st.floats(1.0, 100.0), st.sampled_from([1e-3, 1e4]))),
            "verticalAperture": draw(st.one_of(st.floats(1.0, 100.0), st.sampled_from([1e-3, 1e4]))),
            "clippingRange": draw(st.sampled_from([(0.1, 1000.0), (1.0, 1e6), (1e-6, 1e9), (0.0, 10.0)])),
            # physical camera (issue 13): thin lens, exposure, lens distortion
            "fStop": draw(st.sampled_from([0.0, 0.0, 1.4, 16.0, 1e-3, 1e6])),
            "focusDistance": draw(st.sampled_from([1.0, 10.0, 1e-6, 1e9])),
            "exposure": draw(st.sampled_from([0.0, 0.0, 3.0, -20.0, 60.0])),
            "lens": draw(st.sampled_from([None, None, "opencvPinhole", "opencvFisheye", "ftheta", "kannalaBrandtK3",
                                           "bogus"])),
            "lensK": draw(st.sampled_from([0.0, -0.3, 0.2, 1e3, -1e5])),
        }

    @st.composite
    def points_curves(draw):
        kind = draw(st.sampled_from(["Points", "BasisCurves"]))
        n = draw(st.integers(0, 8))
        spec = {"type": kind, "points": [draw(vec3) for _ in range(n)], "double_sided": False,
                "widths": draw(st.one_of(st.none(), st.lists(size, min_size=1, max_size=1),
                                         st.lists(size, min_size=n, max_size=n)))}
        if kind == "BasisCurves":
            spec["curve_type"] = draw(st.sampled_from(["linear", "cubic"]))
            spec["basis"] = draw(st.sampled_from(["bezier", "bspline", "catmullRom"]))
            spec["wrap"] = draw(st.sampled_from(["nonperiodic", "periodic", "pinned"]))
            spec["counts"] = [n] if draw(st.booleans()) or n < 2 else [n // 2, n - n // 2]
            # oriented ribbons: authored normals of any interpolation, a count that may not fit, zero or
            # tangent-parallel normals
            spec["normals"] = draw(st.one_of(st.none(), st.tuples(
                st.sampled_from(["constant", "uniform", "vertex", "varying"]),
                st.lists(st.sampled_from([(0, 0, 1), (0, 1, 1), (1, 0, 0), (0, 0, 0)]) | vec3, min_size=1,
                         max_size=9))))
        return spec

    @st.composite
    def gprim(draw):
        spec = draw(st.one_of(mesh(), implicit(), points_curves()))
        spec["display_color"] = draw(st.one_of(st.none(), colour))
        spec["xform"] = draw(xform())
        spec["material"] = draw(st.one_of(st.none(), st.integers(0, 3)))
        return spec

    # Deliberate mistakes.  "refuse": must raise a WarpRtError; "any": may be refused or tolerated.
    mistakes = st.sampled_from([
        ("nan_point", "refuse"), ("inf_point", "refuse"), ("nan_translate", "refuse"),
        ("index_out_of_range", "refuse"), ("negative_radius", "refuse"), ("nan_light_intensity", "refuse"),
        ("nan_material", "refuse"), ("wrong_type_roughness", "refuse"), ("negative_count", "refuse"),
        ("missing_reference", "any"), ("mtlx_reference", "any"), ("nan_camera", "refuse"),
        ("nan_width", "refuse"),
    ])

    @st.composite
    def stage(draw):
        return {
            "up_axis": draw(st.sampled_from(["Y", "Z"])),
            "meters_per_unit": draw(st.sampled_from([1.0, 0.01, 1e-6])),
            "gprims": draw(st.lists(gprim(), min_size=1, max_size=4)),
            "materials": draw(st.lists(material(), min_size=0, max_size=4)),
            "lights": draw(st.lists(light(), min_size=0, max_size=3)),
            "cameras": draw(st.lists(camera(), min_size=0, max_size=1)),
            "instancer": draw(st.one_of(st.none(), st.tuples(st.integers(0, 5), st.booleans()))),
            "mistake": draw(st.one_of(st.none(), st.none(), mistakes)),
            "render": {
                "max_depth": draw(st.integers(1, 6)),
                "spp": draw(st.integers(1, RENDER_SPP)),
                "fresnel": draw(st.sampled_from(["exact", "schlick"])),
                "sampler": draw(st.sampled_from(["sobol", "independent"])),
                "shadows": draw(st.booleans()),
            },
            "bad_float": draw(bad_float),
            "oversize": draw(st.integers(0, 9)) == 0,  # also ask for an image too large to allocate
            # warp_rt.live: random env counts and transforms of the first gprim (huge, tiny, degenerate, NaN)
            "live": draw(st.fixed_dictionaries({
                "envs": st.integers(1, 4),
                "moves": st.lists(st.tuples(st.integers(0, 4), st.sampled_from(LIVE_SCALES),
                                            st.sampled_from(LIVE_OFFSETS), st.floats(-720.0, 720.0)),
                                  min_size=1, max_size=3),
            })),
            # motion blur / rolling shutter: the first gprim moves over [0, 1] (read at time 0)
            "motion": draw(st.one_of(st.none(), st.fixed_dictionaries({
                "shutter": st.sampled_from([(0.0, 1.0), (-0.5, 0.5), (0.5, 0.5), (0.0, 1e-6)]),
                "dt": st.sampled_from([(1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1e20, 0.0, 0.0), (0.0, 1e-30, 0.0)]),
                "rot": st.sampled_from([0.0, 90.0, 180.0, 360.0, 720.0]),
                "rolling": st.sampled_from([None, "topToBottom", "rightToLeft"]),
                "deform": st.booleans(),
                # the first light moves too (posed at each sample's time: device.motion.light_at), and may
                # shrink to nothing or stretch past float32 areas at the shutter's close
                "light": st.booleans(),
                "light_scale": st.sampled_from([(1.0, 1.0, 1.0), (0.0, 0.0, 0.0), (1e-20, 1e20, 1.0)]),
            }))),
        }

    return stage()


# ---------------------------------------------------------------------------
# Writing a description as a USD stage (pxr)
# ---------------------------------------------------------------------------


def _author_lens(prim, model: str, k: float) -> None:
    """omni:lensdistortion attributes of one model (issue 13), with coefficient ``k`` as k1."""
    from pxr import Gf, Sdf

    prim.CreateAttribute("omni:lensdistortion:model", Sdf.ValueTypeNames.Token).Set(model)
    ns = f"omni:lensdistortion:{model}"
    if model == "ftheta":
        values = {"nominalWidth": 64.0, "nominalHeight": 48.0, "maxFov": 200.0, "k0": 0.0, "k1": 0.03, "k2": k * 1e-4}
        prim.CreateAttribute(f"{ns}:opticalCenter", Sdf.ValueTypeNames.Float2).Set(Gf.Vec2f(31.5, 23.5))
    elif model == "kannalaBrandtK3":  # r = k0 theta + k1 theta^3 + ... [px]
        values = {"nominalWidth": 64.0, "nominalHeight": 48.0, "maxFov": 200.0, "k0": 30.0, "k1": k, "k2": 0.1}
        prim.CreateAttribute(f"{ns}:opticalCenter", Sdf.ValueTypeNames.Float2).Set(Gf.Vec2f(31.5, 23.5))
    else:
        values = {"fx": 40.0, "fy": 40.0, "cx": 31.5, "cy": 23.5, "k1": k}
        prim.CreateAttribute(f"{ns}:imageSize", Sdf.ValueTypeNames.Int2).Set(Gf.Vec2i(64, 48))
    for name, value in values.items():
        prim.CreateAttribute(f"{ns}:{name}", Sdf.ValueTypeNames.Float).Set(value)


def _apply_xform(prim, spec: dict) -> None:
    from pxr import Gf, UsdGeom

    xf = UsdGeom.Xformable(prim)
    if spec["kind"] == "trs":
        xf.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*spec["t"]))
        xf.AddRotateXYZOp().Set(Gf.Vec3f(*spec["r"]))
        xf.AddScaleOp().Set(Gf.Vec3f(*spec["s"]))
    elif spec["kind"] == "matrix":
        m = spec["m"]  # column convention (rows of the 3x4 affine map); USD stores the transpose
        rows = [[m[r][c] for r in range(4)] for c in range(4)]
        xf.AddTransformOp().Set(Gf.Matrix4d(*[v for row in rows for v in row]))


#: The roughness input of each fuzzed material model (the target of the material mistakes).
ROUGHNESS_INPUT = {"UsdPreviewSurface": "roughness", "OmniPBR": "reflection_roughness_constant",
                   "standard_surface": "specular_roughness", "OmniGlass": "frosting_roughness"}


def _write_model_shader(mat, shader, model: str, m: dict) -> None:
    """An OmniPBR / OmniGlass (MDL source asset) or MaterialX standard_surface shader with ``m``'s values."""
    from pxr import Gf, Sdf

    F = Sdf.ValueTypeNames

    def put(name, value):
        if isinstance(value, tuple | list):
            shader.CreateInput(name, F.Color3f).Set(Gf.Vec3f(*value))
        else:
            shader.CreateInput(name, F.Float).Set(float(value))

    if model == "standard_surface":
        shader.CreateIdAttr("ND_standard_surface_surfaceshader")
        for name, value in (("base_color", m["diffuseColor"]), ("metalness", m["metallic"]),
                            ("specular_roughness", m["roughness"]), ("transmission", 1.0 - m["opacity"]),
                            ("specular_IOR", m["ior"]), ("coat", m["clearcoat"]), ("emission", 1.0),
                            ("emission_color", m["emissiveColor"]),
                            # the optional lobes (warp_rt.rendering.bsdf.opaque) from values already drawn, so stored
                            # fuzz cases replay unchanged: Oren-Nayar, sheen, coloured coat
                            ("diffuse_roughness", m.get("diffuseRoughness", m["roughness"])),
                            ("sheen", m.get("sheen", m["metallic"])), ("coat_color", m["specularColor"])):
            put(name, value)
        mat.CreateSurfaceOutput("mtlx").ConnectToSource(shader.CreateOutput("surface", F.Token))
        return
    shader.SetSourceAsset(Sdf.AssetPath(f"{model}.mdl"), "mdl")
    shader.SetSourceAssetSubIdentifier(model, "mdl")
    if model == "OmniPBR":
        for name, value in (("diffuse_color_constant", m["diffuseColor"]), ("metallic_constant", m["metallic"]),
                            ("reflection_roughness_constant", m["roughness"]), ("opacity_constant", m["opacity"]),
                            ("emissive_color", m["emissiveColor"]), ("emissive_intensity", 1.0)):
            put(name, value)
        shader.CreateInput("enable_emission", F.Bool).Set(max(m["emissiveColor"]) > 0)
        shader.CreateInput("enable_opacity", F.Bool).Set(m["opacity"] < 1.0)
    else:
        put("glass_ior", m["ior"])
        put("frosting_roughness", m["roughness"])
        put("glass_color", m["diffuseColor"])
    mat.CreateSurfaceOutput("mdl").ConnectToSource(shader.CreateOutput("out", F.Token))


def _author_motion(stage, path: str, motion: dict, axis: str):
    """Time samples on prim ``path``: a translation by motion["dt"] and a turn by motion["rot"] degrees
    about ``axis`` over [0, 1]; its Xformable."""
    from pxr import Gf, UsdGeom

    xf = UsdGeom.Xformable(stage.GetPrimAtPath(path))
    op = xf.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble, "motion")
    op.Set(Gf.Vec3d(0.0, 0.0, 0.0), 0.0)
    op.Set(Gf.Vec3d(*motion["dt"]), 1.0)
    rot = getattr(xf, f"AddRotate{axis}Op")(UsdGeom.XformOp.PrecisionFloat, "motion")
    rot.Set(0.0, 0.0)
    rot.Set(float(motion["rot"]), 1.0)
    return xf


def write_stage(spec: dict, path: str) -> None:
    """Write the stage description ``spec`` (see :func:`strategies`) to ``path`` (.usda)."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, Vt

    stage = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(stage, spec["up_axis"])
    UsdGeom.SetStageMetersPerUnit(stage, spec["meters_per_unit"])
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    mistake = spec["mistake"][0] if spec["mistake"] else None
    bad = spec["bad_float"]

    materials = []
    for i, m in enumerate(spec["materials"]):
        mat = UsdShade.Material.Define(stage, f"/World/Looks/M{i}")
        shader = UsdShade.Shader.Define(stage, f"/World/Looks/M{i}/PBR")
        model = m.get("model", "UsdPreviewSurface")
        if model == "UsdPreviewSurface":
            shader.CreateIdAttr("UsdPreviewSurface")
            for name in ("diffuseColor", "emissiveColor", "specularColor"):
                shader.CreateInput(name, Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*m[name]))
            for name in ("metallic", "roughness", "opacity", "ior", "clearcoat"):
                shader.CreateInput(name, Sdf.ValueTypeNames.Float).Set(float(m[name]))
            shader.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(int(m["useSpecularWorkflow"]))
            mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
        else:  # the same values under the MDL / MaterialX names (warp_rt.usd.shading)
            _write_model_shader(mat, shader, model, m)
        materials.append(mat)
    if materials and mistake in ("nan_material", "wrong_type_roughness"):
        shader = UsdShade.Shader.Get(stage, "/World/Looks/M0/PBR")
        name = ROUGHNESS_INPUT[spec["materials"][0].get("model", "UsdPreviewSurface")]
        if mistake == "nan_material":
            shader.CreateInput(name, Sdf.ValueTypeNames.Float).Set(bad)
        else:
            shader.GetPrim().RemoveProperty(f"inputs:{name}")
            shader.CreateInput(name, Sdf.ValueTypeNames.String).Set("rough")

    gprim_paths = []
    for i, g in enumerate(spec["gprims"]):
        path = f"/World/G{i}"
        kind = g["type"]
        if kind == "Mesh":
            mesh = UsdGeom.Mesh.Define(stage, path)
            points = [tuple(p) for p in g["points"]]
            mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in points]))
            mesh.CreateFaceVertexCountsAttr(Vt.IntArray(list(g["counts"])))
            mesh.CreateFaceVertexIndicesAttr(Vt.IntArray(list(g["indices"])))
            mesh.CreateSubdivisionSchemeAttr(g.get("scheme", "none"))
            if g.get("scheme", "none") != "none":
                mesh.CreateInterpolateBoundaryAttr(g["boundary"])
                mesh.CreateCreaseIndicesAttr(Vt.IntArray(g["crease_indices"]))
                mesh.CreateCreaseLengthsAttr(Vt.IntArray(g["crease_lengths"]))
                mesh.CreateCreaseSharpnessesAttr(Vt.FloatArray(g["crease_sharpnesses"]))
                mesh.CreateCornerIndicesAttr(Vt.IntArray(g["corner_indices"]))
                mesh.CreateCornerSharpnessesAttr(Vt.FloatArray(g["corner_sharpnesses"]))
                mesh.CreateHoleIndicesAttr(Vt.IntArray(g["holes"]))
            if g["normals"] is not None:
                mesh.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(*n) for n in g["normals"]]))
                mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
            prim = mesh
        elif kind in ("Points", "BasisCurves"):
            prim = getattr(UsdGeom, kind).Define(stage, path)
            prim.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in g["points"]]))
            if g["widths"] is not None:
                prim.CreateWidthsAttr(Vt.FloatArray([float(w) for w in g["widths"]]))
                prim.SetWidthsInterpolation(UsdGeom.Tokens.constant if len(g["widths"]) == 1 else UsdGeom.Tokens.vertex)
            if kind == "BasisCurves":
                prim.CreateCurveVertexCountsAttr(Vt.IntArray(list(g["counts"])))
                prim.CreateTypeAttr(g["curve_type"])
                prim.CreateBasisAttr(g["basis"])
                prim.CreateWrapAttr(g["wrap"])
                if g.get("normals") is not None:
                    interp, values = g["normals"]
                    prim.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(*v) for v in values]))
                    prim.SetNormalsInterpolation(interp)
        else:
            prim = getattr(UsdGeom, kind).Define(stage, path)
            for name in ("radius", "height", "size", "width", "length"):
                if name in g:
                    prim.GetPrim().GetAttribute(name).Set(float(g[name]))
            if kind not in ("Cube", "Sphere"):
                prim.GetPrim().GetAttribute("axis").Set(g["axis"])
        gp = UsdGeom.Gprim(prim.GetPrim())
        gp.CreateDoubleSidedAttr(bool(g["double_sided"]))
        if g.get("left_handed"):
            gp.CreateOrientationAttr(UsdGeom.Tokens.leftHanded)
        _apply_xform(prim.GetPrim(), g["xform"])
        if g.get("display_color") is not None:
            gp.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*g["display_color"])]))
        if g.get("color_interpolation"):
            colours = [Gf.Vec3f(0.1 + 0.8 * (k % 2), 0.5, 0.9 - 0.8 * (k % 3 == 0)) for k in range(g["color_count"])]
            gp.CreateDisplayColorPrimvar(g["color_interpolation"]).Set(Vt.Vec3fArray(colours))
        if g["material"] is not None and g["material"] < len(materials):
            api = UsdShade.MaterialBindingAPI.Apply(prim.GetPrim())
            api.Bind(materials[g["material"]])
        gprim_paths.append((path, g))

    meshes = [(p, g) for p, g in gprim_paths if g["type"] == "Mesh" and g["points"]]
    if mistake in ("nan_point", "inf_point") and meshes:
        p, g = meshes[0]
        pts = [tuple(v) for v in g["points"]]
        pts[0] = (bad if mistake == "nan_point" else math.inf, pts[0][1], pts[0][2])
        UsdGeom.Mesh.Get(stage, p).GetPointsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*v) for v in pts]))
    if mistake == "index_out_of_range" and meshes:
        p, g = meshes[0]
        UsdGeom.Mesh.Get(stage, p).GetFaceVertexCountsAttr().Set(Vt.IntArray([3]))
        UsdGeom.Mesh.Get(stage, p).GetFaceVertexIndicesAttr().Set(Vt.IntArray([0, 0, len(g["points"]) + 5]))
    if mistake == "negative_count" and meshes:
        p, g = meshes[0]
        UsdGeom.Mesh.Get(stage, p).GetFaceVertexCountsAttr().Set(Vt.IntArray([-3]))
    if mistake == "nan_translate" and gprim_paths:
        xf = UsdGeom.Xformable(stage.GetPrimAtPath(gprim_paths[0][0]))
        xf.ClearXformOpOrder()
        xf.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble, "bad").Set(Gf.Vec3d(0.0, bad, 0.0))
    if mistake == "negative_radius":
        UsdGeom.Sphere.Define(stage, "/World/NegativeBall").CreateRadiusAttr(-1.0)
    if mistake == "missing_reference":
        ref = stage.DefinePrim("/World/Ref")
        ref.GetReferences().AddReference("./definitely_missing_asset.usda")
    if mistake == "mtlx_reference":  # usd-core cannot read MaterialX: a warning, the rest renders
        Path(stage.GetRootLayer().realPath).with_name("look.mtlx").write_text('<?xml version="1.0"?><materialx version="1.38"/>\n')
        stage.DefinePrim("/World/MtlxRef").GetReferences().AddReference("./look.mtlx")
    points = [(p, g) for p, g in gprim_paths if g["type"] == "Points" and g["points"]]
    if mistake == "nan_width" and points:
        UsdGeom.Points.Get(stage, points[0][0]).GetWidthsAttr().Set(Vt.FloatArray([bad]))

    for i, light in enumerate(spec["lights"]):
        cls = getattr(UsdLux, light["type"])
        lp = cls.Define(stage, f"/World/L{i}")
        lp.CreateIntensityAttr(float(light["intensity"]))
        lp.CreateExposureAttr(float(light["exposure"]))
        lp.CreateNormalizeAttr(bool(light["normalize"]))
        lp.CreateColorAttr(Gf.Vec3f(*light["color"]))
        for name in ("radius", "width", "height", "length", "angle"):
            if name in light:
                lp.GetPrim().GetAttribute(f"inputs:{name}").Set(float(light[name]))
        if "treatAsPoint" in light:
            lp.CreateTreatAsPointAttr(bool(light["treatAsPoint"]))
        if "treatAsLine" in light:
            lp.CreateTreatAsLineAttr(bool(light["treatAsLine"]))
        for j, portal in enumerate(light.get("portals", ())):
            pp = UsdLux.PortalLight.Define(stage, f"/World/L{i}Portal{j}")
            pp.CreateWidthAttr(float(portal["width"]))
            pp.CreateHeightAttr(float(portal["height"]))
            _apply_xform(pp.GetPrim(), portal["xform"])
            lp.GetPortalsRel().AddTarget(pp.GetPath())
        if "links" in light:  # gprim indices that may not exist: a collection naming nothing is fine
            api = UsdLux.LightAPI(lp.GetPrim())
            for name, coll in (("lightLink", api.GetLightLinkCollectionAPI()),
                               ("shadowLink", api.GetShadowLinkCollectionAPI())):
                coll.CreateIncludeRootAttr(bool(light["links"]["includeRoot"]))
                for g in light["links"][name]:
                    rel = coll.GetExcludesRel() if light["links"]["includeRoot"] else coll.GetIncludesRel()
                    rel.AddTarget(Sdf.Path(f"/World/G{g}"))
        if "shaping" in light:
            shaping = UsdLux.ShapingAPI.Apply(lp.GetPrim())
            for name, value in light["shaping"].items():
                attr = shaping.GetPrim().CreateAttribute(
                    f"inputs:shaping:{name}", Sdf.ValueTypeNames.Color3f if name == "focusTint" else Sdf.ValueTypeNames.Float)
                attr.Set(Gf.Vec3f(*value) if name == "focusTint" else float(value))
        _apply_xform(lp.GetPrim(), light["xform"])
    if mistake == "nan_light_intensity":
        UsdLux.SphereLight.Define(stage, "/World/BadLight").CreateIntensityAttr(bad)

    for i, cam in enumerate(spec["cameras"]):
        c = UsdGeom.Camera.Define(stage, f"/World/Cam{i}")
        c.CreateProjectionAttr(cam["projection"])
        c.CreateFocalLengthAttr(float(cam["focalLength"]))
        c.CreateHorizontalApertureAttr(float(cam["horizontalAperture"]))
        c.CreateVerticalApertureAttr(float(cam["verticalAperture"]))
        c.CreateClippingRangeAttr(Gf.Vec2f(*cam["clippingRange"]))
        c.CreateFStopAttr(float(cam["fStop"]))
        c.CreateFocusDistanceAttr(float(cam["focusDistance"]))
        c.CreateExposureAttr(float(cam["exposure"]))
        if cam["lens"] is not None:
            _author_lens(c.GetPrim(), cam["lens"], float(cam["lensK"]))
        _apply_xform(c.GetPrim(), cam["xform"])
    if mistake == "nan_camera":
        c = UsdGeom.Camera.Define(stage, "/World/BadCam")
        c.CreateFocalLengthAttr(bad)

    motion = spec.get("motion")
    if motion and motion.get("light") and spec["lights"]:
        xf = _author_motion(stage, "/World/L0", motion, "X")
        scale = xf.AddScaleOp(UsdGeom.XformOp.PrecisionFloat, "motion")
        scale.Set(Gf.Vec3f(1.0, 1.0, 1.0), 0.0)
        scale.Set(Gf.Vec3f(*motion["light_scale"]), 1.0)
    if motion and gprim_paths:
        _author_motion(stage, gprim_paths[0][0], motion, "Z")
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(gprim_paths[0][0]))
        if motion["deform"] and mesh and gprim_paths[0][1].get("points"):
            # the authored points, a deliberate NaN/Inf point included: the samples replace the default at every
            # time, so keys made from the spec's clean points hid the mistake (a false finding, tenth run)
            pts = list(mesh.GetPointsAttr().Get())
            mesh.GetPointsAttr().Set(Vt.Vec3fArray(pts), 0.0)
            mesh.GetPointsAttr().Set(Vt.Vec3fArray([v * 2.0 for v in pts]), 1.0)
        for i in range(len(spec["cameras"])):
            c = UsdGeom.Camera.Get(stage, f"/World/Cam{i}")
            c.CreateShutterOpenAttr(float(motion["shutter"][0]))
            c.CreateShutterCloseAttr(float(motion["shutter"][1]))
            if motion["rolling"]:
                c.GetPrim().CreateAttribute("omni:rtx:rollingShutter:scanOrder", Sdf.ValueTypeNames.Token).Set(
                    motion["rolling"])
                c.GetPrim().CreateAttribute("omni:rtx:rollingShutter:lineOffset", Sdf.ValueTypeNames.Double2).Set(
                    Gf.Vec2d(1.0, 1000.0))

    if spec["instancer"] is not None and gprim_paths:
        count, use_scales = spec["instancer"]
        inst = UsdGeom.PointInstancer.Define(stage, "/World/Instancer")
        proto_root = stage.DefinePrim("/World/Instancer/Prototypes")
        proto = stage.DefinePrim("/World/Instancer/Prototypes/P0")
        proto.GetReferences().AddInternalReference(gprim_paths[0][0])
        del proto_root
        inst.CreatePrototypesRel().SetTargets([proto.GetPath()])
        inst.CreateProtoIndicesAttr(Vt.IntArray([0] * count))
        inst.CreatePositionsAttr(Vt.Vec3fArray([Gf.Vec3f(float(k), 0.0, 0.0) for k in range(count)]))
        if use_scales:
            inst.CreateScalesAttr(Vt.Vec3fArray([Gf.Vec3f(float(k), 1.0, 1e-6) for k in range(count)]))
        if motion:  # PointInstancer motion blur: time-sampled positions, angular velocities [deg/s]
            dt = Gf.Vec3f(*motion["dt"])
            inst.GetPositionsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(float(k), 0.0, 0.0) for k in range(count)]), 0.0)
            inst.GetPositionsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(float(k), 0.0, 0.0) + dt for k in range(count)]), 1.0)
            inst.CreateAngularVelocitiesAttr(Vt.Vec3fArray([Gf.Vec3f(0.0, 0.0, float(motion["rot"]) * 24.0)] * count))
    stage.Save()


# ---------------------------------------------------------------------------
# The worker: load + render + checks (runs in a child process)
# ---------------------------------------------------------------------------


def check_film(film, integrator: str) -> list[str]:
    """Problems with a Film's numbers (empty when all is well)."""
    import numpy as np

    problems = []
    beauty = film.beauty
    if not np.all(np.isfinite(beauty)):
        problems.append(f"{integrator}: beauty has {int((~np.isfinite(beauty)).sum())} NaN/Inf values")
    elif beauty[..., :3].min() < 0.0:
        problems.append(f"{integrator}: negative beauty {float(beauty[..., :3].min()):g}")
    hit = film.aovs.get("instance_id")
    for name, arr in film.aovs.items():
        if arr.dtype.kind != "f":
            continue
        if np.isnan(arr).any():
            problems.append(f"{integrator}: AOV {name} has NaN")
        elif name.startswith("distance") and hit is not None:
            if not np.all(np.isfinite(arr[hit > 0])) or not np.all(np.isposinf(arr[hit == 0])):
                problems.append(f"{integrator}: AOV {name} is not finite exactly where geometry is hit")
        elif not name.startswith("distance") and not np.all(np.isfinite(arr)):
            problems.append(f"{integrator}: AOV {name} has Inf")
    return problems


def check_annotations(scene, film, settings) -> list[str]:
    """Problems with the dataset annotations of a raycast Film (empty when all is well)."""
    import numpy as np

    from warp_rt.core.camera_model import camera_model
    from warp_rt.datasets.annotations import annotate
    from warp_rt.rendering.plan import resolve_resolution, select_camera

    settings = settings.validate()
    width, height = resolve_resolution(scene, settings)
    model = camera_model(select_camera(scene, settings, width, height), width, height, scene.conform_policy)
    problems = []
    for a in annotate(scene, film, model, settings):
        x0, y0, x1, y1 = a.loose
        t0, s0, t1, s1 = a.tight
        if not (0 <= x0 <= t0 <= t1 <= x1 < width and 0 <= y0 <= s0 <= s1 <= y1 < height):
            problems.append(f"annotations: {a.prim}: tight {a.tight} not inside loose {a.loose} inside the image")
        if not 0.0 <= a.visible_fraction <= 1.0:
            problems.append(f"annotations: {a.prim}: visible fraction {a.visible_fraction}")
        if not (np.all(np.isfinite(a.box_lo)) and np.all(np.isfinite(a.box_hi)) and np.all(np.isfinite(a.object_to_camera))):
            problems.append(f"annotations: {a.prim}: non-finite 3D box")
    return problems


def check_lidar(scene) -> list[str]:
    """Scan the stage with a small lidar at the origin (divergence, dual returns, noise): problems found.

    Invariants: finite coordinates and angles, ranges inside [min, max], intensity >= 0, echoes of a beam
    ordered by range, and one vs two threads giving the same bytes.
    """
    import numpy as np

    from warp_rt.sensors.lidar import LidarSettings, LidarSpec, scan

    spec = LidarSpec(name="fuzz", pattern="rotating",
                     pattern_params={"elevation_deg": LIDAR_ELEVATIONS, "columns": LIDAR_COLUMNS, "rate_hz": 10.0},
                     min_range_m=1e-3, max_range_m=1e4, divergence_h_rad=2e-3, divergence_v_rad=2e-3,
                     sub_ray_rings=1, min_echo_separation_m=0.05, range_sigma_m=1e-3).validate()
    clouds = [scan(scene, np.eye(4), LidarSettings(spec=spec, returns="dual", seed=1, threads=t)) for t in (1, 2)]
    pts = clouds[0]
    problems = []
    if clouds[0].tobytes() != clouds[1].tobytes():
        problems.append("lidar: cloud differs between 1 and 2 threads")
    problems += _check_lidar_returns(scene, spec)
    problems += _check_lidar_columns(scene)
    for name in ("x", "y", "z", "intensity", "reflectivity", "azimuth", "elevation", "time"):
        if not np.all(np.isfinite(pts[name])):
            problems.append(f"lidar: {name} has NaN/Inf")
    if len(pts) and (pts["intensity"].min() < 0 or pts["reflectivity"].min() < 0):
        problems.append("lidar: negative intensity")
    mpu = float(scene.metrics.meters_per_unit) or 1.0
    r = np.sqrt(pts["x"].astype(np.float64) ** 2 + pts["y"] ** 2 + pts["z"] ** 2)
    if len(pts) and (r.max() > spec.max_range_m * 1.01 + 10 * spec.range_sigma_m):
        problems.append(f"lidar: range {r.max():g} m beyond the maximum (metersPerUnit {mpu:g})")
    return problems


def _check_lidar_columns(scene) -> list[str]:
    """An ideal-beam lidar (no divergence) whose neighbouring columns are 0.5 degrees apart, so that its beams go
    four at a time as packets where the scene allows (sensors.lidar.kernels.PACKETS): the cloud equals the one
    beam a thread's, byte for byte."""
    import numpy as np

    from warp_rt.sensors.lidar import LidarSettings, LidarSpec, kernels, scan

    spec = LidarSpec(name="fuzz-ideal", pattern="rotating",
                     pattern_params={"elevation_deg": LIDAR_ELEVATIONS, "columns": 720, "rate_hz": 10.0},
                     min_range_m=1e-3, max_range_m=1e4).validate()
    settings = LidarSettings(spec=spec, noise=False, threads=2)
    packed = scan(scene, np.eye(4), settings)
    kernels.PACKETS = False
    try:
        single = scan(scene, np.eye(4), settings)
    finally:
        kernels.PACKETS = True
    if packed.tobytes() != single.tobytes():
        return ["lidar: the ideal beams' column packets differ from one beam a thread"]
    return []


def _check_lidar_returns(scene, spec) -> list[str]:
    """The stage's sub-ray hits grouped into echoes (sensors.lidar.returns' per-beam kernel) equal the independent
    per-beam reference of tests/lidar_returns_reference.py, bit for bit, in every return mode."""
    import numpy as np

    from warp_rt.sensors.lidar import LidarSettings, _plan, _trace
    from warp_rt.sensors.lidar.returns import RETURN_MODES, group_returns

    ref = harness.tests_module("lidar_returns_reference")  # validated by tests/sensors/lidar/test_returns.py
    hits = _trace(_plan(scene, np.eye(4), LidarSettings(spec=spec, noise=False, threads=1), 0))
    problems = []
    for mode in RETURN_MODES:
        args = (hits["range"], hits["power"], hits["instance_id"], hits["semantic_id"], spec.min_range_m,
                spec.max_range_m, spec.min_echo_separation_m, mode)
        bad = ref.differences(group_returns(*args), ref.reference_returns(*args))
        if bad:
            problems.append(f"lidar: {mode} returns differ from the per-beam reference ({', '.join(bad)})")
    return problems


def check_recording(scene, film, folder: str) -> list[str]:
    """Record the raycast film and a fuzz-lidar scan with warp_rt.io.McapRecorder, decode the file with rosbags
    (an independent reader): the cloud's bytes, the image's pixels and the CameraInfo's K must come back."""
    from pathlib import Path

    import numpy as np
    from rosbags.highlevel import AnyReader

    from warp_rt.io import McapRecorder
    from warp_rt.io.capture import record_film
    from warp_rt.io.ros2 import packed_little_endian
    from warp_rt.output.png import to_srgb8
    from warp_rt.sensors.lidar import LidarSettings, LidarSpec, scan_frame

    spec = LidarSpec(name="fuzz", pattern="rotating",
                     pattern_params={"elevation_deg": LIDAR_ELEVATIONS, "columns": LIDAR_COLUMNS, "rate_hz": 10.0},
                     min_range_m=1e-3, max_range_m=1e4).validate()
    result = scan_frame(scene, np.eye(4), LidarSettings(spec=spec, seed=1, threads=1))
    path = Path(folder) / "fuzz.mcap"
    with McapRecorder(path) as rec:
        rec.add_scan(result.points, result.stamp_seconds, "fuzz_lidar", result.sensor_to_world)
        record_film(rec, film, 0.0)
    problems = []
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            data = np.asarray(msg.data, np.uint8).tobytes() if hasattr(msg, "data") else b""
            if conn.topic == "/fuzz_lidar/points" and data != packed_little_endian(result.points).tobytes():
                problems.append("recording: the decoded cloud differs from the scan")
            if conn.topic.endswith("/image_raw") and "depth" not in conn.topic and \
                    data != to_srgb8(np.asarray(film.beauty)).tobytes():
                problems.append("recording: the decoded image differs from the film")
            calib = film.metadata.get("calibration")
            if conn.msgtype == "sensor_msgs/msg/CameraInfo" and calib is not None and \
                    not np.array_equal(np.asarray(msg.k), np.asarray(calib["K"], np.float64).ravel()):
                problems.append("recording: CameraInfo K differs from camera.json")
    path.unlink()
    return problems


#: Scales and offsets of the live moves (check_live): degenerate, mirrored, huge, tiny, beyond float32, NaN.
LIVE_SCALES = (1.0, -1.0, 0.0, 1e-20, 1e20, 1e39, float("nan"))
LIVE_OFFSETS = (0.0, 1.0, -1e-30, 1e30, float("inf"))


def check_live(scene, live_spec: dict, camera_settings=None) -> list[str]:
    """Move the first object of a LiveScene with random envs and transforms: problems found.

    Invariants: a move is applied or refused with a one-line SettingsError (and a refused move changes no scan);
    untouched envs scan exactly as the unmoved scene; a moved env scans as a one-env live scene given the same
    pose, with 1 and 2 threads alike; every point is finite; the same moves as a wp.array are accepted or refused
    as numpy's, writing the same rows; with ``camera_settings``, capture_all equals each env's capture.
    """
    import numpy as np

    from warp_rt import SettingsError
    from warp_rt.live import LiveScene
    from warp_rt.sensors.lidar import LidarSettings, LidarSpec

    paths = [p for p, _ in scene.instance_paths.values()] + list(scene.shapes.path)
    if not paths:
        return []
    spec = LidarSpec(name="fuzz", pattern="rotating",
                     pattern_params={"elevation_deg": LIDAR_ELEVATIONS, "columns": LIDAR_COLUMNS, "rate_hz": 10.0},
                     min_range_m=1e-3, max_range_m=1e4).validate()
    problems = []
    envs = int(live_spec["envs"])
    live = LiveScene(scene, envs=envs)
    try:
        from warp_rt.sensors.lidar import scan_frame

        def cloud(ls, k, threads=1):
            return scan_frame(ls.env_scene(k), np.eye(4), LidarSettings(spec=spec, noise=False, threads=threads)).points

        rest = cloud(live, 0)
        moved = {}
        for env, scale, offset, yaw in live_spec["moves"]:
            c, s_ = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
            m = np.eye(4)
            m[:3, :3] = scale * np.array([[c, s_, 0], [-s_, c, 0], [0, 0, 1]])
            m[3, :3] = offset
            k = env % (envs + 1)  # sometimes one past the last env: must be refused
            before = cloud(live, min(k, envs - 1))
            try:
                live.set_transform(paths[0], m, env=k)
                moved[k] = m
            except SettingsError as err:
                if "\n" in str(err).strip():
                    problems.append(f"live: multi-line SettingsError {err!r}")
                if cloud(live, min(k, envs - 1)).tobytes() != before.tobytes():
                    problems.append(f"live: a refused move ({err}) changed the scan")
        for k in range(envs):
            pts = cloud(live, k)
            for name in ("x", "y", "z"):
                if not np.all(np.isfinite(pts[name])):
                    problems.append(f"live: env {k} {name} has NaN/Inf")
            if k not in moved and pts.tobytes() != rest.tobytes():
                problems.append(f"live: env {k} (not moved) differs from the unmoved scene")
            if k in moved:
                one = LiveScene(scene)
                one.set_transform(paths[0], moved[k])
                if cloud(one, 0).tobytes() != pts.tobytes() or cloud(live, k, 2).tobytes() != pts.tobytes():
                    problems.append(f"live: env {k} differs from a one-env scene with its pose, or with 2 threads")
                one.close()
        problems += _check_live_device_transforms(scene, paths[0], envs, live_spec["moves"])
        if camera_settings is not None:
            problems += _check_live_capture_all(live, camera_settings, paths[0])
    finally:
        live.close()
    if camera_settings is not None:
        problems += check_live_packets(scene, paths, envs, live_spec["moves"], camera_settings)
    return problems


def check_live_packets(scene, paths: list, envs: int, moves: list, settings) -> list[str]:
    """A live scene whose every prototype has a wide BVH of its own (WIDE_OBJECT_MIN_TRIANGLES 1), its objects
    given random transforms in every env (rotated, scaled 1e-2 to 1e2, moved; the fuzz case's moves on the first):
    the depth camera's AOV-only capture_all in 2x2 packet tiles (query.packet_closest through the top level)
    equals the one-ray-per-thread capture (shell.PACKET_TILES off): the distances bit for bit on every pixel, the
    other AOVs on all but ties (at most 1% of the pixels)."""
    import numpy as np

    from warp_rt import SettingsError
    from warp_rt.live import LiveScene
    from warp_rt.rendering.accel import wide_bvh
    from warp_rt.rendering.integrators import shell

    keep = wide_bvh.WIDE_OBJECT_MIN_TRIANGLES
    wide_bvh.WIDE_OBJECT_MIN_TRIANGLES = 1
    try:
        live = LiveScene(scene, envs=envs)
    finally:
        wide_bvh.WIDE_OBJECT_MIN_TRIANGLES = keep
    problems = []
    try:
        if not wide_bvh.packet_host(live.base.data):  # cut-outs, or no mesh: no top-level packets
            return []
        rng = np.random.default_rng(len(paths) * 7 + envs)
        for k in range(envs):
            for j, path in enumerate(paths[:6]):
                q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
                m = np.eye(4)
                m[:3, :3] = q * 10.0 ** rng.uniform(-2, 2)
                m[3, :3] = rng.normal(size=3) * 2.0
                if j == 0 and moves:
                    _, scale, offset, yaw = moves[k % len(moves)]
                    c, s_ = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
                    m[:3, :3] = scale * np.array([[c, s_, 0], [-s_, c, 0], [0, 0, 1]])
                    m[3, :3] = offset
                try:
                    live.set_transform(path, m, env=k)
                except SettingsError:
                    pass  # refused with one line (check_live checks that)
        aovs = ("distance_to_camera", "distance_to_image_plane", "normals", "instance_id")
        # 96 pixels across: a tile's rays within wide_packet.coherent's 2.6 degrees for views up to ~120 degrees
        cam = live.camera(None, settings.replace(aovs=aovs, spp=1, denoise=False, integrator="raycast", width=96,
                                                 height=72), beauty=False)
        tiles = cam.capture_all()
        shell.PACKET_TILES = False
        try:
            single = cam.capture_all()
        finally:
            shell.PACKET_TILES = True
        for k, (a, b) in enumerate(zip(tiles, single)):
            for name in aovs:
                x, y = np.asarray(a.aovs[name]), np.asarray(b.aovs[name])
                if name.startswith("distance"):
                    if x.tobytes() != y.tobytes():
                        problems.append(f"live packets: env {k} {name} differs from one ray per thread's")
                    continue
                diff = (x != y).reshape(x.shape[0], x.shape[1], -1).any(-1)
                if np.mean(diff) > 0.01:
                    problems.append(f"live packets: env {k} {name} differs from one ray per thread's on "
                                    f"{np.mean(diff):.1%} of the pixels")
    finally:
        live.close()
    return problems


def _check_live_device_transforms(scene, path: str, envs: int, moves: list) -> list[str]:
    """The moves as one wp.array (mat44d) per step: accepted or refused exactly as the numpy path, with the
    same object rows (the device-side check and conversion, live.device_transforms)."""
    import numpy as np
    import warp as wp

    from warp_rt import SettingsError
    from warp_rt.live import LiveScene

    problems = []
    a, b = LiveScene(scene, envs=envs), LiveScene(scene, envs=envs)
    try:
        for _, scale, offset, yaw in moves:
            c, s_ = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
            m = np.eye(4)
            m[:3, :3] = scale * np.array([[c, s_, 0], [-s_, c, 0], [0, 0, 1]])
            m[3, :3] = offset
            ms = np.stack([m] * envs)
            errs = []
            for live, arg in ((a, ms), (b, wp.array(ms, dtype=wp.mat44d, device="cpu"))):
                try:
                    live.set_transforms(path, arg)
                    errs.append(None)
                except SettingsError as err:
                    errs.append(str(err))
            if (errs[0] is None) != (errs[1] is None):
                problems.append(f"live: numpy and wp.array transforms disagree on {m.tolist()}: {errs}")
            if any(not np.array_equal(ta.o2w, tb.o2w) for ta, tb in zip(a.tables, b.tables)):
                problems.append("live: wp.array transforms wrote other object rows than the numpy path")
    finally:
        a.close()
        b.close()
    return problems


def _check_live_capture_all(live, settings, path: str) -> list[str]:
    """capture_all (one launch over every env) equals each env's capture, beauty and AOVs, byte for byte; after
    env 0's ``path`` moves, the same camera (its plans and film kept from the last step: live.capture.CaptureCache)
    captures every env as a new camera does."""
    import numpy as np

    from warp_rt import SettingsError

    def same(a, b) -> bool:
        return a.beauty.tobytes() == b.beauty.tobytes() and all(a.aovs[n].tobytes() == b.aovs[n].tobytes()
                                                                 for n in b.aovs)

    problems = []
    cam = live.camera(None, settings)
    for k, film in enumerate(cam.capture_all()):
        if not same(film, cam.capture(k)):
            problems.append(f"live: capture_all env {k} differs from capture(env={k})")
    m = np.eye(4)
    m[3, :3] = (0.125, -0.25, 0.0625)
    try:
        live.set_transform(path, m, env=0)
    except SettingsError:
        return problems  # a prim the live scene refuses to move (checked above)
    for k, (kept, fresh) in enumerate(zip(cam.capture_all(), live.camera(None, settings).capture_all())):
        if not same(kept, fresh):
            problems.append(f"live: env {k} after a move: the kept camera's capture differs from a new camera's")
    return problems


def check_radar(scene) -> list[str]:
    """Scan the stage with a small FMCW radar at the origin (all around: two scans, +X and -X): problems found.

    Invariants: finite detection fields, ranges inside [min, max], radial velocities inside +-v_max, and
    one vs two threads giving the same bytes (detections and ADC cube).
    """
    import numpy as np

    from warp_rt.sensors.radar import RadarSettings, RadarSpec, scan_frame

    spec = RadarSpec(name="fuzz", adc_samples=32, loops_per_frame=8, tx=3, rx=2, tube_spacing_deg=6.0,
                     azimuth_fov_deg=180.0, elevation_fov_deg=120.0, min_range_m=0.01, max_range_m=100.0,
                     cfar_training_cells=2, cfar_guard_cells=1, ramp_end_time_us=20.0, sample_rate_ksps=2000.0,
                     slope_mhz_per_us=5.0, tx_positions_halfwl=((0, 0), (2, 0), (1, 1))).validate()  # rows in z
    problems = []
    flip = np.diag([-1.0, -1.0, 1.0, 1.0])
    for pose in (np.eye(4), flip):
        runs = [scan_frame(scene, pose, RadarSettings(spec=spec, seed=1, threads=t)) for t in (1, 2)]
        d = runs[0].detections
        if d.tobytes() != runs[1].detections.tobytes() or runs[0].cube.tobytes() != runs[1].cube.tobytes():
            problems.append("radar: detections differ between 1 and 2 threads")
        for name in d.dtype.names:
            if d.dtype[name].kind == "f" and not np.all(np.isfinite(d[name])):
                problems.append(f"radar: {name} has NaN/Inf")
        if not np.all(np.isfinite(runs[0].cube)):
            problems.append("radar: the ADC cube has NaN/Inf")
        if len(d) and (d["range"].min() < spec.min_range_m - spec.range_resolution_m
                       or d["range"].max() > spec.max_range_m + spec.range_resolution_m):
            problems.append(f"radar: range {d['range'].min():g}..{d['range'].max():g} m outside the limits")
        if len(d) and np.abs(d["radial_velocity"]).max() > spec.max_velocity_mps * 1.01:
            problems.append("radar: radial velocity beyond +-v_max")
        if len(d) and not np.allclose(np.sqrt(d["x"].astype(np.float64) ** 2 + d["y"] ** 2 + d["z"] ** 2),
                                      d["range"], rtol=1e-4, atol=1e-4):
            problems.append("radar: x y z off the sphere of the detection's range")
    problems += _radar_recording_problems(runs[0])
    problems += check_live_radar(scene, spec)
    return problems


def _radar_recording_problems(result) -> list[str]:
    """The detections recorded with McapRecorder (as ``warp-rt radar -o x.mcap``) and decoded by rosbags."""
    import tempfile
    from pathlib import Path

    import numpy as np
    from rosbags.highlevel import AnyReader

    from warp_rt.io import McapRecorder
    from warp_rt.io.ros2 import packed_little_endian

    problems = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "radar.mcap"
        with McapRecorder(path) as rec:
            rec.add_scan(result.detections, 0.0, "fuzz_radar", result.sensor_to_world, topic="detections")
        with AnyReader([path]) as reader:
            for conn, _, raw in reader.messages():
                msg = reader.deserialize(raw, conn.msgtype)
                if conn.topic == "/fuzz_radar/detections" and np.asarray(msg.data, np.uint8).tobytes() != \
                        packed_little_endian(result.detections).tobytes():
                    problems.append("radar: the decoded MCAP detections differ from the scan")
    return problems


def check_live_radar(scene, spec) -> list[str]:
    """The radar in a two-env LiveScene with the first object moved in env 1, twice: env 0 scans as the batch
    radar of the unmoved scene (bit for bit); env 1's scans are finite, their velocities inside +-v_max."""
    import numpy as np

    from warp_rt import SettingsError
    from warp_rt.live import LiveScene
    from warp_rt.sensors.radar import RadarSettings, scan_frame

    paths = [p for p, _ in scene.instance_paths.values()] + list(scene.shapes.path)
    if not paths:
        return []
    settings = RadarSettings(spec=spec, seed=1, threads=1)
    problems = []
    live = LiveScene(scene, envs=2)
    try:
        radar = live.radar(np.eye(4), settings)
        for step in (1, 2):
            m = np.eye(4)
            m[3, :3] = (0.25 * step, 0.0, 0.0)
            try:
                live.set_transform(paths[0], m, env=1)
            except SettingsError:
                pass  # a prim the live scene cannot move (refused with one line)
            d0, d1 = radar.scan_all()
            if step == 1 and d0.tobytes() != scan_frame(scene, np.eye(4), settings).detections.tobytes():
                problems.append("live radar: env 0 (not moved) differs from the batch scan")
            for name in d1.dtype.names:
                if d1.dtype[name].kind == "f" and not np.all(np.isfinite(d1[name])):
                    problems.append(f"live radar: env 1 {name} has NaN/Inf")
            if len(d1) and np.abs(d1["radial_velocity"]).max() > spec.max_velocity_mps * 1.01:
                problems.append("live radar: radial velocity beyond +-v_max")
    finally:
        live.close()
    return problems


def _box_rays(scene, seed: int):
    """The traversal checks' rays: 2,000 random rays through the scene's box (from up to a quarter of it
    outside) and a pinhole's fan (32 x 32 rays 0.6 degrees apart toward the box's centre): coherent rays, which
    the ray-cast API traces four at a time as packets (raycast_api.PACKETS).  (origins, directions) as float32
    [N, 3], or None for a box beyond float32."""
    import numpy as np

    lo, hi = (np.asarray(v, np.float64) for v in scene.bounds())
    rng = np.random.default_rng(seed)
    o = lo + (hi - lo) * rng.uniform(-0.25, 1.25, (2000, 3))
    d = lo + (hi - lo) * rng.uniform(0.0, 1.0, (2000, 3)) - o
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-30)
    eye = lo + (hi - lo) * rng.uniform(-0.5, 1.5, 3)
    ax = (lo + hi) / 2 - eye
    if np.linalg.norm(ax) > 0:  # (a box of one point has no fan)
        ax /= np.linalg.norm(ax)
        ux = np.cross(ax, [0.0, 0.0, 1.0] if abs(ax[2]) < 0.9 else [1.0, 0.0, 0.0])
        ux /= np.linalg.norm(ux)
        uy = np.cross(ax, ux)
        g = np.tan(np.radians(np.linspace(-10.0, 10.0, 32)))
        gx, gy = np.meshgrid(g, g)
        fan = ax + gx.reshape(-1, 1) * ux + gy.reshape(-1, 1) * uy
        o = np.concatenate([o, np.tile(eye, (len(fan), 1))])
        d = np.concatenate([d, fan / np.linalg.norm(fan, axis=1, keepdims=True)])
    with np.errstate(over="ignore"):  # a box near the float32 limit: such rays are skipped
        o32, d32 = o.astype(np.float32), d.astype(np.float32)
    if not (np.isfinite(o32).all() and np.isfinite(d32).all()):
        return None
    return o32, d32


def check_flat_traversal(scene) -> list[str]:
    """Random rays through the scene's box with its flattened BVH on and off (when it has one)."""
    import numpy as np
    import warp as wp

    from warp_rt.rendering.raycast_api import cast_rays_prebuilt
    from warp_rt.rendering.device_scene import device_scene_for

    ds = device_scene_for(scene, "cpu")
    flat = ds.data.geom.flat_mesh
    if int(flat) == 0:
        return []
    rays = _box_rays(scene, seed=5)
    if rays is None:
        return []  # a box beyond float32: no rays to compare
    o32, d32 = rays
    try:
        t_flat = cast_rays_prebuilt(ds, o32, d32, threads=1)["t"]
        ds.data.geom.flat_mesh = wp.uint64(0)
        t_two = cast_rays_prebuilt(ds, o32, d32, threads=1)["t"]
    finally:
        ds.data.geom.flat_mesh = flat
    problems = []
    if np.isnan(t_flat).any():
        problems.append("flat traversal: NaN t")
    hit_f, hit_t = np.isfinite(t_flat), np.isfinite(t_two)
    if np.mean(hit_f != hit_t) > 0.01:
        problems.append(f"flat traversal: hit/miss differs from two-level on {np.mean(hit_f != hit_t):.1%} of rays")
    both = hit_f & hit_t
    if both.any() and np.mean(~np.isclose(t_flat[both], t_two[both], rtol=1e-3, atol=0.0)) > 0.01:
        problems.append("flat traversal: t differs from two-level on > 1% of common hits")
    return problems


def check_lambert_lobes(scene, settings) -> list[str]:
    """The path render of ``settings`` with the scene's Features and with ``specular`` forced on, when the Features
    leave it off: the same beauty and AOVs bit for bit (NaN for NaN)."""
    import dataclasses

    import numpy as np

    from warp_rt.rendering.plan import plan_render
    from warp_rt.rendering.renderer import render_with_features

    features = plan_render(scene, settings).features
    if features.specular:
        return []
    lambert = render_with_features(scene, settings, features)
    general = render_with_features(scene, settings, dataclasses.replace(features, specular=True))
    same = np.array_equal(lambert.beauty, general.beauty, equal_nan=True) and all(
        np.array_equal(lambert.aovs[k], general.aovs[k], equal_nan=True) for k in lambert.aovs)
    return [] if same else ["Lambert-only lobes: the path image differs from the one with specular forced on"]


def check_packet_tiles(scene, film) -> list[str]:
    """The raycast film rendered again one pixel per thread (integrators.shell.PACKET_TILES off) when its render ran
    2x2 pixel tiles traced as packets (``shell.packet_tiles``): hit and miss on every pixel as the packet render's,
    beauty and every AOV the same on all but ties (a ray through an edge shared by two triangles at the same t may
    name the other one: at most 1% of the pixels, their distances within 1e-5 relative)."""
    import numpy as np

    from warp_rt.rendering.device_scene import device_scene_for
    from warp_rt.rendering.integrators import shell
    from warp_rt.rendering.renderer import render

    settings = film.plan.settings
    if not shell.packet_tiles([device_scene_for(scene, settings.device)], settings.device, 0):
        return []
    shell.PACKET_TILES = False
    try:
        single = render(scene, settings)
    finally:
        shell.PACKET_TILES = True
    problems = []
    d_tiles = np.asarray(film.aovs.get("distance_to_camera", np.zeros(1)))
    d_single = np.asarray(single.aovs.get("distance_to_camera", np.zeros(1)))
    if not np.array_equal(np.isfinite(d_tiles), np.isfinite(d_single)):
        problems.append("packet tiles: hit/miss differs from the one-pixel-per-thread render")
    both = np.isfinite(d_tiles) & np.isfinite(d_single)
    if both.any() and not np.allclose(d_tiles[both], d_single[both], rtol=1e-5, atol=0.0):
        problems.append("packet tiles: distance_to_camera off by more than 1e-5 relative")
    for name, a, b in [("beauty", film.beauty, single.beauty)] + [(k, film.aovs[k], single.aovs.get(k))
                                                                  for k in film.aovs]:
        a, b = np.asarray(a), np.asarray(b)
        if a.shape != b.shape:
            problems.append(f"packet tiles: {name} shape {a.shape} against {b.shape}")
            continue
        same = (a == b) | (np.isnan(a) & np.isnan(b)) if a.dtype.kind == "f" else a == b
        same = same.reshape(a.shape[0], a.shape[1], -1).all(-1)
        if np.mean(~same) > 0.01:
            problems.append(f"packet tiles: {name} differs from the one-pixel-per-thread render on "
                            f"{np.mean(~same):.1%} of the pixels")
    return problems


def check_wide_traversal(scene) -> list[str]:
    """Random rays through the scene's box and a pinhole's fan of coherent rays (traced as packets) with its
    wide BVHs (the fast path's ``SceneData.geom.wide_on`` and the per-object ``geom.proto_wide_on``,
    accel.wide_bvh) on and off: the same hits and the same t, bit for bit (the same triangle but for ties: not
    compared); and the packets on sixteen lanes (accel.wide_bvh.PACKET16), on four and one ray a thread: the
    same t bit for bit, the same normal where the triangle is the same.  A scene of several objects is also uploaded without the flat mesh (as warp_rt.live does), so the
    per-object wide BVHs are the ones traced."""
    from warp_rt.rendering.device_scene import build_device_scene, device_scene_for

    problems = _check_wide(scene, device_scene_for(scene, "cpu"))
    if len(scene.instances.prototype) > 1:
        problems += [f"two-level upload: {p}" for p in _check_wide(scene, build_device_scene(scene, "cpu", flat=False))]
    return problems


def _check_wide(scene, ds) -> list[str]:
    """check_wide_traversal on one device scene ``ds`` of ``scene``."""
    import numpy as np
    import warp as wp

    from warp_rt.rendering.raycast_api import cast_rays_prebuilt

    geom = ds.data.geom
    protos_on = geom.proto_wide_on
    if not geom.wide_on and not protos_on.numpy().any():
        return []
    rays = _box_rays(scene, seed=6)
    if rays is None:
        return []
    o32, d32 = rays
    wide_on = geom.wide_on
    from warp_rt.rendering import raycast_api
    from warp_rt.rendering.accel import wide_bvh

    problems = []
    try:
        wide = cast_rays_prebuilt(ds, o32, d32, threads=1)
        t_wide = wide["t"]
        # the packets' other variants: four lanes (PACKET16 off) and one ray a thread (PACKETS off)
        wide_bvh.PACKET16 = False
        t_p4 = cast_rays_prebuilt(ds, o32, d32, threads=1)["t"]
        wide_bvh.PACKET16 = True
        raycast_api.PACKETS = False
        single = cast_rays_prebuilt(ds, o32, d32, threads=1)
        raycast_api.PACKETS = True
        for name, t in (("four-lane packets", t_p4), ("one ray a thread", single["t"])):
            if not np.array_equal(t.view(np.uint32), t_wide.view(np.uint32)):
                problems.append(f"wide BVH: sixteen-lane packets' t differs from {name}'s on "
                                f"{np.mean(t != t_wide):.2%} of rays")
        same = (single["prim"] == wide["prim"]) & np.isfinite(t_wide)
        if not np.array_equal(single["normal"][same].view(np.uint32), wide["normal"][same].view(np.uint32)):
            problems.append("wide BVH: the packets' normals differ from one ray a thread's")
        geom.wide_on = 0
        geom.proto_wide_on = wp.zeros_like(protos_on)
        t_ref = cast_rays_prebuilt(ds, o32, d32, threads=1)["t"]
    finally:
        geom.wide_on = wide_on
        geom.proto_wide_on = protos_on
        wide_bvh.PACKET16 = True
        raycast_api.PACKETS = True
    # issue 31's rule: the same hits as wp.mesh_query_ray, t within 1e-6 relative.  Bit for bit almost always; where
    # two triangles coincide to float32 rounding (a capsule of height 1e-7 at 1e12: its caps) the two trees may
    # return the other of the two, an ulp or two apart (tests/stability/test_fuzz_regressions.py, finding 16)
    hit_w, hit_r = np.isfinite(t_wide), np.isfinite(t_ref)
    if not np.array_equal(hit_w, hit_r):
        problems.append(f"wide BVH: hit or miss differs from mesh_query_ray on {np.mean(hit_w != hit_r):.2%} of rays")
    both = hit_w & hit_r
    rel = np.abs(t_wide[both].astype(np.float64) - t_ref[both]) / np.maximum(np.abs(t_ref[both].astype(np.float64)),
                                                                             1e-30)
    if rel.size and rel.max() > 1e-6:
        problems.append(f"wide BVH: t differs from mesh_query_ray by more than 1e-6 relative on "
                        f"{np.mean(rel > 1e-6):.2%} of the hits")
    return problems


def run_case(spec: dict, workdir: str) -> dict:
    """Load and render one stage description; returns {status, message, seconds}."""

    start = time.perf_counter()
    path = os.path.join(workdir, "case.usda")
    if os.path.exists(path):
        os.remove(path)
    write_stage(spec, path)
    must_refuse = bool(spec["mistake"]) and spec["mistake"][1] == "refuse" and mistake_applies(spec)
    with warnings.catch_warnings(record=True) as raw:  # issue 19: no raw library warning may escape
        warnings.simplefilter("always")
        from warp_rt.core.library_warnings import DEVELOPER_WARNINGS

        for category in DEVELOPER_WARNINGS:  # hidden from users by warp-rt (and by Python) anyway
            warnings.simplefilter("ignore", category)
        result = _load_and_render(spec, path, must_refuse, start)
    if raw and result["status"] != "finding":
        w = raw[0]
        return {"status": "finding", "message": f"raw {w.category.__name__} ({len(raw)} in all): {w.message} "
                                                f"({os.path.basename(w.filename)}:{w.lineno})"}
    return result


def _load_and_render(spec: dict, path: str, must_refuse: bool, start: float) -> dict:
    """The body of run_case: load, render with every integrator, check the films (and the oversize refusal)."""
    from warp_rt import RenderSettings, ResourceError, WarpRtError, load_stage, render

    try:
        scene = load_stage(path, time=0.0 if spec.get("motion") else None)
    except WarpRtError as err:
        text = str(err)
        if "\n" in text.strip():
            return {"status": "finding", "message": f"multi-line error: {text!r}"}
        return {"status": "refused", "message": text, "seconds": time.perf_counter() - start}
    except Exception as err:  # noqa: BLE001 - the point of fuzzing
        return {"status": "finding", "message": f"load_stage raised {type(err).__name__}: {err}",
                "traceback": traceback.format_exc()}
    if must_refuse:
        return {"status": "finding", "message": f"accepted a stage with mistake {spec['mistake'][0]}"}
    problems = []
    refused = []
    raycast_film = None
    for integrator in INTEGRATORS:
        knobs = spec.get("render", {"max_depth": RENDER_MAX_DEPTH, "spp": RENDER_SPP})
        settings = RenderSettings(width=RENDER_WIDTH, height=RENDER_HEIGHT, integrator=integrator, threads=1,
                                  shadow_samples=2, glossy_samples=2, **knobs)
        try:
            film = render(scene, settings)
        except WarpRtError as err:
            refused.append(f"{integrator}: {err}")
            continue
        except Exception as err:  # noqa: BLE001
            return {"status": "finding", "message": f"render({integrator}) raised {type(err).__name__}: {err}",
                    "traceback": traceback.format_exc()}
        problems += check_film(film, integrator)
        if integrator == "path" and not problems:
            try:
                problems += check_lambert_lobes(scene, settings)
            except Exception as err:  # noqa: BLE001
                return {"status": "finding", "message": f"Lambert lobes check raised {type(err).__name__}: {err}",
                        "traceback": traceback.format_exc()}
        if integrator == "raycast":
            raycast_film = film
        if integrator == "raycast" and not problems:
            try:
                problems += check_annotations(scene, film, settings)
            except WarpRtError as err:
                refused.append(f"annotations: {err}")
            except Exception as err:  # noqa: BLE001
                return {"status": "finding", "message": f"annotate raised {type(err).__name__}: {err}",
                        "traceback": traceback.format_exc()}
    if spec.get("oversize"):  # refused before allocating, one line, a ResourceError
        try:
            render(scene, RenderSettings(width=300000, height=300000))
            problems.append("a 300000 x 300000 render was not refused")
        except ResourceError as err:
            if "\n" in str(err).strip():
                problems.append(f"multi-line ResourceError: {err!r}")
        except WarpRtError:
            pass  # refused for another reason first (e.g. a camera that cannot make an image)
        except Exception as err:  # noqa: BLE001
            return {"status": "finding", "message": f"oversized render raised {type(err).__name__}: {err}",
                    "traceback": traceback.format_exc()}
    try:
        problems += check_flat_traversal(scene)
        problems += check_wide_traversal(scene)
        if raycast_film is not None:
            problems += check_packet_tiles(scene, raycast_film)
    except Exception as err:  # noqa: BLE001
        return {"status": "finding", "message": f"flat traversal check raised {type(err).__name__}: {err}",
                "traceback": traceback.format_exc()}
    try:
        if spec.get("live"):
            problems += check_live(scene, spec["live"], raycast_film.plan.settings if raycast_film else None)
    except WarpRtError as err:
        refused.append(f"live: {err}")
    except Exception as err:  # noqa: BLE001
        return {"status": "finding", "message": f"live scene raised {type(err).__name__}: {err}",
                "traceback": traceback.format_exc()}
    try:
        problems += check_lidar(scene)
    except WarpRtError as err:
        refused.append(f"lidar: {err}")
    except Exception as err:  # noqa: BLE001
        return {"status": "finding", "message": f"lidar scan raised {type(err).__name__}: {err}",
                "traceback": traceback.format_exc()}
    if raycast_film is not None and not problems:
        try:
            problems += check_recording(scene, raycast_film, os.path.dirname(os.path.abspath(path)))
        except WarpRtError as err:
            refused.append(f"recording: {err}")
        except Exception as err:  # noqa: BLE001
            return {"status": "finding", "message": f"MCAP recording raised {type(err).__name__}: {err}",
                    "traceback": traceback.format_exc()}
    if spec.get("radar"):
        try:
            problems += check_radar(scene)
        except WarpRtError as err:
            refused.append(f"radar: {err}")
        except Exception as err:  # noqa: BLE001
            return {"status": "finding", "message": f"radar scan raised {type(err).__name__}: {err}",
                    "traceback": traceback.format_exc()}
    if problems:
        return {"status": "finding", "message": "; ".join(problems)}
    return {"status": "refused" if refused else "ok", "message": "; ".join(refused),
            "seconds": time.perf_counter() - start}


def mistake_applies(spec: dict) -> bool:
    """Whether the deliberate mistake could be written into this stage (it needs a mesh, a material...)."""
    name = spec["mistake"][0]
    meshes = [g for g in spec["gprims"] if g["type"] == "Mesh" and g["points"]]
    if name in ("nan_point", "inf_point", "index_out_of_range", "negative_count"):
        return bool(meshes)
    if name == "nan_translate":
        return bool(spec["gprims"])
    if name == "nan_width":
        return any(g["type"] == "Points" and g["points"] for g in spec["gprims"])
    if name in ("nan_material", "wrong_type_roughness"):
        # refused only when the material is used: bound to a drawn prim
        return any(g["material"] == 0 for g in spec["gprims"]) and bool(spec["materials"])
    return True


def worker_main(conn, workdir: str) -> None:
    """Serve cases from ``conn`` until it closes."""
    import logging

    logging.disable(logging.WARNING)  # warp_rt warns about skipped content; the parent needs results only
    import warp as wp

    wp.config.quiet = True
    while True:
        try:
            spec = conn.recv()
        except EOFError:
            return
        try:
            result = run_case(spec, workdir)
        except Exception as err:  # noqa: BLE001 - e.g. pxr refusing to write the description
            result = {"status": "harness_error", "message": f"{type(err).__name__}: {err}",
                      "traceback": traceback.format_exc()}
        conn.send(result)


class Worker:
    """A child process running cases, restarted after a crash or a hang."""

    def __init__(self, workdir: str):
        self.workdir = workdir
        self.ctx = mp.get_context("spawn")
        self.proc = None
        self.conn = None

    def start(self) -> None:
        parent, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(target=worker_main, args=(child, self.workdir), daemon=True)
        self.proc.start()
        child.close()
        self.conn = parent

    def run(self, spec: dict, timeout: float) -> dict:
        if self.proc is None or not self.proc.is_alive():
            self.start()
        self.conn.send(spec)
        if not self.conn.poll(timeout):
            self.proc.kill()
            self.proc.join()
            self.proc = None
            return {"status": "finding", "message": f"hang: no result within {timeout:.0f} s"}
        try:
            return self.conn.recv()
        except EOFError:
            code = self.proc.exitcode
            self.proc.join()
            self.proc = None
            return {"status": "finding", "message": f"worker died (exit code {code})"}

    def stop(self) -> None:
        if self.proc is not None:
            self.conn.close()
            self.proc.join(10)
            if self.proc.is_alive():
                self.proc.kill()


# ---------------------------------------------------------------------------
# Driver
# ---------------------------------------------------------------------------


def refusal_kind(message: str, workdir: str) -> str:
    """A short key for a refusal message: the culprit and the reason, without the file path."""
    text = message.replace(os.path.join(workdir, "case.usda") + ": ", "")
    text = "".join(c for c in text if not c.isdigit())
    return text[:70]


class _TimeUp(Exception):
    pass


def fuzz(minutes: float, out: Path, seed: int, case_timeout: float, radar: bool = False) -> dict:
    """Run hypothesis-generated cases until ``minutes`` have passed; returns statistics."""
    from hypothesis import HealthCheck, Phase, given
    from hypothesis import seed as hseed
    from hypothesis import settings as hsettings

    out.mkdir(parents=True, exist_ok=True)
    stats = {"cases": 0, "ok": 0, "refused": 0, "findings": 0, "harness_errors": 0, "max_case_seconds": 0.0,
             "statuses": {}}
    deadline = time.monotonic() + 60.0 * minutes
    workdir = tempfile.mkdtemp(prefix="warp_rt_fuzz_")
    worker = Worker(workdir)
    stage_strategy = strategies()

    @hsettings(max_examples=EXAMPLES_PER_RUN, deadline=None, database=None, phases=[Phase.generate],
               suppress_health_check=list(HealthCheck), print_blob=False)
    @given(spec=stage_strategy)
    def one(spec):
        if radar:  # --radar: the case also runs check_radar (recorded in the spec, so replays do too)
            spec = {**spec, "radar": True}
        if time.monotonic() > deadline:
            raise _TimeUp
        t0 = time.monotonic()
        result = worker.run(spec, case_timeout)
        elapsed = time.monotonic() - t0
        stats["cases"] += 1
        stats["max_case_seconds"] = max(stats["max_case_seconds"], elapsed)
        status = result["status"]
        if status == "finding":
            stats["findings"] += 1
            n = stats["findings"]
            (out / f"{n:03d}.json").write_text(json.dumps({"spec": spec, "result": result}, indent=1))
            try:
                write_stage(spec, str(out / f"{n:03d}.usda"))
            except Exception:  # noqa: BLE001
                pass
            print(f"[{stats['cases']}] FINDING {n}: {result['message'][:300]}", flush=True)
        elif status == "harness_error":
            stats["harness_errors"] += 1
            print(f"[{stats['cases']}] harness error: {result['message'][:200]}", flush=True)
        else:
            stats[status] += 1
            key = refusal_kind(result["message"], workdir) if status == "refused" else "ok"
            stats["statuses"][key] = stats["statuses"].get(key, 0) + 1
        if stats["cases"] % 10 == 0:
            left = (deadline - time.monotonic()) / 60.0
            print(f"[{stats['cases']}] ok {stats['ok']} refused {stats['refused']} findings {stats['findings']} "
                  f"({left:.1f} min left)", flush=True)

    run = 0
    try:
        while time.monotonic() < deadline:
            try:
                hseed(seed * 100003 + run)(one)()
            except _TimeUp:
                break
            except Exception as err:  # noqa: BLE001 - a harness failure must not end the run
                if isinstance(getattr(err, "__cause__", None), _TimeUp) or "_TimeUp" in repr(err):
                    break
                print(f"hypothesis run {run} ended: {type(err).__name__}: {err}", flush=True)
            run += 1
    finally:
        worker.stop()
    stats["runs"] = run + 1
    stats["minutes"] = minutes
    (out / "stats.json").write_text(json.dumps(stats, indent=1))
    return stats


def replay(paths: list[Path]) -> int:
    """Run saved findings again (in this process, so a debugger or traceback is at hand)."""
    workdir = tempfile.mkdtemp(prefix="warp_rt_replay_")
    failed = 0
    for path in paths:
        spec = json.loads(Path(path).read_text())["spec"]
        result = run_case(spec, workdir)
        failed += result["status"] == "finding"
        print(f"{path}: {result['status']}: {result['message'][:300]}")
        if "traceback" in result:
            print(result["traceback"])
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="how long to fuzz (default 10)")
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "out" / "fuzz", help="findings directory")
    parser.add_argument("--seed", type=int, default=0, help="hypothesis seed base")
    parser.add_argument("--case-timeout", type=float, default=DEFAULT_CASE_TIMEOUT, help="hang limit per case [s]")
    parser.add_argument("--radar", action="store_true",
                        help="also scan every case with a small FMCW radar at the origin (check_radar)")
    parser.add_argument("--replay", type=Path, nargs="*", help="re-run finding .json files in-process and exit")
    args = parser.parse_args(argv)
    if args.replay:
        return replay(args.replay)
    stats = fuzz(args.minutes, args.out, args.seed, args.case_timeout, radar=args.radar)
    print(json.dumps(stats, indent=1))
    return 1 if stats["findings"] else 0


if __name__ == "__main__":
    sys.exit(main())
