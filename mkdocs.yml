# The documentation site: `mkdocs serve` (live preview at http://127.0.0.1:8000), `mkdocs build --strict`.
# Pages live in docs/. To add a page, put docs/<name>.md there and add ONE line under its section in
# `nav` below.
# tests/project/test_docs.py builds the site with --strict (a link to a missing file or image fails) and fails
# when a page in docs/ is not in the nav, or the nav names a page that does not exist.
site_name: warp_rt
site_description: A physically based ray tracer and sensor simulator for USD stages, in NVIDIA Warp kernels
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true

validation:
  omitted_files: info
  absolute_links: warn
  unrecognized_links: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide:
      - Rendering and outputs: rendering.md
      - USD support: usd.md
      - Camera and sensor: camera.md
      - Materials: materials.md
      - Lights: lights.md
      - Debugging rays: rays.md
      - What accuracy costs: cost.md
      - Large work and interruption: large-work.md
      - Stability: stability.md
  - Sensors:
      - Lidar and depth cameras: lidar.md
      - Robotics outputs (ROS 2, KITTI): robotics.md
      - Radar: radar.md
      - Live scenes (simulation loops): live.md
  - Datasets: datasets.md
  - CLI reference: cli.md
  - Architecture: architecture.md
  - Performance: performance.md
  - Performance levers: performance-levers.md
  - Testing: testing.md
  - API reference:
      - Facade (warp_rt): api/index.md
      - Scene: api/scene.md
      - Settings and Film: api/settings.md
      - Lidar: api/lidar.md
      - Camera and depth sensors: api/sensors.md
      - Datasets: api/datasets.md
      - Rays, ray casting, cost: api/tools.md
  - Changelog: changelog.md
