"""Lights on the device: what every integrator asks of an emitter, in one place.

Layout:

* ``emitted.py``: what a light emits, textures included: ``make_light_le`` (radiance a ray meets
  on a UsdLux light, RectLight texture:file applied), ``light_is_delta`` (device) and
  ``is_delta_light`` (host, for Features);
* ``sampler.py``: the ONE choice among all emitters (each UsdLux light, the set of emissive
  triangles, the dome) with its probability: ``make_light_sampler(features)`` gives
  ``sample_li`` (next-event estimation) and the pdfs a BSDF-sampled ray needs for MIS;
* ``shaping.py``: UsdLux ShapingAPI (cone, softness, focus, focus tint, IES profiles) as a
  factor on emitted radiance, applied by the sampler, ``light_le``, whitted and raycast
  (``Features.light_shaping``); ``ies.py``: the LM-63 parser;
* ``hits.py``: ``make_lights_met`` -- the lights a ray meets, through a BVH over the
  lights' world boxes (path, reference, whitted), MIS-weighted when given a pdf;
* per-kind sampling/pdf/intersection/irradiance formulas: still in warp_rt.device.light_sample
  (sample_light, light_pdf, light_intersect; dispatched by LightKind tags),
  warp_rt.device.lights (unshadowed irradiance for raycast) and warp_rt.device.environment
  (the dome).  Moving each kind to its own module here is issue 12's remaining step.

How to add a light kind today: a LightKind value (warp_rt.scene), its host reading
(warp_rt.usd.lights), its row in warp_rt.upload.emitters, and one branch in each of
sample_light / light_pdf / light_intersect / light_irradiance_unshadowed, plus
``is_delta_light`` if it is a delta light.  Every integrator then sees it through
``sampler.py`` and ``emitted.py`` without change.
"""
