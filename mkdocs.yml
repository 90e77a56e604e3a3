site_name: ssme-detect
site_description: Model-based fault detection and diagnosis for the Space Shuttle Main Engine
repo_name: ssme-detect
strict: true
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
extra_javascript:
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            members_order: source
            show_root_heading: true
            heading_level: 2
nav:
  - Home: index.md
  - "Tutorial: your own plant": tutorial-own-plant.md
  - The engine model: engine.md
  - Identification and residuals: identification.md
  - Detectors: detection.md
  - Classifier: classify.md
  - Benchmark: benchmark.md
  - Sim-to-real gap: gap.md
  - Monitoring a test stand: monitor.md
  - Command line: cli.md
  - Files, outputs and bad input: files.md
  - Architecture: architecture.md
  - Theory:
      - Alpha-canonical form: theory/alpha-canonical.md
  - API reference:
      - Engine: api/engine.md
      - Identification and residuals: api/ident.md
      - Detectors: api/detect.md
      - Your own plant: api/workflow.md
      - Classifier: api/classify.md
      - Benchmark: api/bench.md
      - Sim-to-real gap: api/gap.md
      - Monitor: api/monitor.md
      - Data and files: api/data.md
