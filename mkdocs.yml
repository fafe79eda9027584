site_name: vgt
site_description: Kinematics and motion planning of variable-geometry-truss (VGT) manipulators
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  scripts/

theme:
  name: material
  font: false          # system fonts: the site loads nothing from other hosts
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo
      accent: deep orange

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Conventions: conventions.md
  - Loads: loads.md
  - Tutorials:
      - Reproducing the paper: tutorials/paper.md
      - Physical plans: tutorials/physical.md
      - Motion: tutorials/motion.md
      - Tracking a tip path: tutorials/tracking.md
      - A real-time servo: tutorials/servo.md
      - Workspace maps: tutorials/workspace.md
      - The 3D viewer: tutorials/viewer.md
  - API reference:
      - vgt: api/vgt.md
      - vgt.scene: api/vgt.scene.md
      - vgt.obstacles: api/vgt.obstacles.md
      - vgt.kernels: api/vgt.kernels.md
      - vgt.geometry: api/vgt.geometry.md
      - vgt.module: api/vgt.module.md
      - vgt.chain: api/vgt.chain.md
      - vgt.truss: api/vgt.truss.md
      - vgt.loads: api/vgt.loads.md
      - vgt.jacobians: api/vgt.jacobians.md
      - vgt.distance: api/vgt.distance.md
      - vgt.planning: api/vgt.planning.md
      - vgt.motion: api/vgt.motion.md
      - vgt.viz: api/vgt.viz.md
      - vgt.maps: api/vgt.maps.md
      - vgt.errors: api/vgt.errors.md
  - Benchmarks: benchmarks.md

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs/scripts/sphinx_roles.py:SphinxRoles
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            show_if_no_docstring: false
            filters: ["!^_"]
            heading_level: 2
