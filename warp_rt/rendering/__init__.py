"""The render core: a Scene on the device, the kernels that trace it, and the Film they fill.

One folder per concept, each with its host upload beside its device code (device code lives in a
``device`` folder or a ``device.py`` module; ``tests/project/test_layout.py`` holds it to that):

- ``device/``       what every kernel shares: the ``SceneData`` structs (``types``), named constants,
                    random streams and the Sobol sampler, shading frames, ``init_warp``
- ``accel/``        the one scene query (``device/query.py``: closest hit, occlusion, hit resolution at the
                    ray's time), the per-object tests and analytic shapes, the padded mesh BVHs, the
                    top-level BVH and its bounds (``upload.py``), the ray-cast kernel
- ``motion/``       motion keys on the device (``device.py``), their tables (``upload.py``), shutter timing
- ``camera/``       projections, lens models, thin lens, exposure (host), the camera ray (``device/``)
- ``materials/``    the material table and textures: device lookups, upload, the texture atlas
- ``bsdf/``         lobes, the layered UsdPreviewSurface model, flags, microfacet building blocks
- ``lights/``       one module per light kind, the registry, the sampler, links, the emitter upload
- ``film/``, ``record/``  the output buffers (device and upload) and the denoiser
- ``integrators/``  the one camera-kernel shell and one module per integrator

Around them: ``features`` (what a render calls for), ``renderer`` (render a Scene), ``resources``
(memory estimates), ``tiles``, ``progressive``, ``parallel`` (CPU launches), ``interrupt``,
``compile_notice``, ``device_scene`` (the composition of the per-part builders: ``build_device_scene``).
"""
