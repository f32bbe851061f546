# The documentation site: `make docs` builds it into site/ (mkdocs build --strict).
site_name: formflight
site_description: Quadrotor trajectory tracking and leader-follower formation flight with sliding-mode control
docs_dir: docs
site_dir: site
strict: true

# README.md as the home page, CONTRIBUTING.md and benchmarks/RESULTS.md as pages, every module on
# its API page, Sphinx markup in the docstrings: docs/hooks.py
hooks:
  - docs/hooks.py
exclude_docs: |
  /hooks.py
not_in_nav: |
  /reproduction/tables/
watch:
  - README.md
  - CONTRIBUTING.md
  - benchmarks/RESULTS.md
  - src/formflight

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

nav:
  - Home: index.md
  - Equations: equations.md
  - Scenario files: scenarios.md
  - Comparing your law: comparing-your-law.md
  - Flying a real vehicle: flying.md
  - Formations of many: formations.md
  - Monte-Carlo sweeps: sweeps.md
  - Reproduction report: reproduction/REPORT.md
  - Outputs: outputs.md
  - Performance: performance.md
  - Benchmark results: benchmarks.md
  - Architecture: architecture.md
  - API reference:
      - formflight.core: api/core.md
      - formflight.model: api/model.md
      - formflight.control: api/control.md
      - formflight.sim: api/sim.md
      - formflight.scenarios: api/scenarios.md
      - formflight.analysis: api/analysis.md
      - formflight.study: api/study.md
      - Command line and build: api/cli.md
  - Contributing: contributing.md

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true
      inline_syntax: [round]
      block_syntax: [dollar]

extra_javascript:
  - javascripts/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - !relative $config_dir/docs/hooks.py
            docstring_style: numpy
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            merge_init_into_class: true
            show_source: false
            show_signature_annotations: true
            separate_signature: true
