site_name: fingerplan
site_description: Stratified motion and manipulation planning for multi-fingered hands
strict: true
theme:
  name: material
nav:
  - Home: index.md
  - Installation: installation.md
  - Tutorial (the egg rotation): tutorial.md
  - How-to guides: howto.md
  - Concepts: concepts.md
  - The physical model: physical_model.md
  - Hands (named, URDF, MJCF): hands.md
  - Objects and meshes: objects.md
  - Sweeps on a cluster: sweeps.md
  - Physics replay in MuJoCo: simulation.md
  - Closed-loop execution: execution.md
  - Trust (bad input, plan files, clusters): trust.md
  - Performance: performance.md
  - Thesis examples:
      - Example 3 and Algorithm 2: examples/example3.md
      - Example 4 (oscillatory inputs): examples/example4.md
      - Section 3.3 (hexapod): examples/hexapod.md
      - Section 5.5 (modified hexapod, CIRs): examples/modified_hexapod.md
      - Section 6.3 (decomposed, HOS): examples/hexapod_hos.md
      - Section 4.3 (egg rotation): examples/egg.md
  - API reference:
      - Core: api/core.md
      - Systems: api/systems.md
      - Model: api/model.md
      - Manipulation: api/manipulation.md
      - Visualisation, command line and sweeps: api/viz.md
      - Physics replay: api/sim.md
      - Closed-loop execution: api/execute.md
      - Errors: api/errors.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            heading_level: 2
            # Classes show their constructor's signature, defaults included (dataclasses too).
            merge_init_into_class: true
            separate_signature: true
markdown_extensions:
  - admonition
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
  - pymdownx.highlight
  - pymdownx.superfences
  - tables
  - toc:
      permalink: true
hooks:
  - docs/hooks/mathjax.py
exclude_docs: |
  hooks/
extra_javascript:
  - javascripts/mathjax.js
  - javascripts/mathjax/tex-svg.js  # served with the site (docs/hooks/mathjax.py): formulas render offline
