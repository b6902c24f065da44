"""Lights on the device: what every integrator asks of an emitter, in one place.

Layout (one module per emitter kind, as pbrt-v4's lights and Mitsuba's emitter plugins):

* ``point.py``, ``sphere.py``, ``rect.py``, ``disk.py``, ``cylinder.py``, ``distant.py``: the
  UsdLux kinds stored in the light table, each with its ``sample_li``, ``pdf_li``,
  ``intersect`` (emitted radiance a ray meets), ``irradiance`` (unshadowed, raycast),
  ``is_delta``/``delta`` and, for the RectLight, ``texture_factor`` (texture:file);
* ``registry.py``: the ordered list of those modules (the tag is ``scene.LightKind``) and the
  ONE generated dispatch per operation, ``make_light_dispatch`` / ``dispatch_for(features)``,
  which also applies the shared emission factors (texture, ShapingAPI) in one place;
  ``is_delta_light`` (host, for Features);
* ``dome.py``: the DomeLight (radiance lookup, importance sampling by luminance, pdf);
* ``emissive_triangles.py``: emissive meshes, one row per triangle, chosen by power;
* ``common.py``: the LightSample struct, named tolerances, shared sampling helpers;
* ``sampler.py``: the ONE choice among all emitters (each UsdLux light, the set of emissive
  triangles, the dome) with its probability: ``make_light_sampler(features)`` gives
  ``sample_li`` (next-event estimation) and the pdfs a BSDF-sampled ray needs for MIS;
* ``hits.py``: ``make_lights_met`` -- the lights a ray meets, through a BVH over the
  lights' world boxes (path, reference, whitted), MIS-weighted when given a pdf;
* ``shaping.py``: UsdLux ShapingAPI (cone, softness, focus, focus tint, IES profiles) as a
  factor on emitted radiance (``Features.light_shaping``); ``ies.py``: the LM-63 parser.

How to add a light kind: a ``LightKind`` value (warp_rt.core.scene), its host reading
(warp_rt.usd.lights), a module here with the functions listed in ``registry.py`` (and
``local_half_extent`` if rays can hit it), and one line in ``registry.KIND_MODULES``.
Every integrator then sees it through the dispatch, ``sampler.py`` and ``hits.py``.
"""
