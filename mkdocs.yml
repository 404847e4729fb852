site_name: pwsys
site_description: Piecewise-linear hybrid systems with exact transitions, steady states and frequency sweeps from YAML models
docs_dir: docs
strict: true
nav:
  - Getting started: index.md
  - Writing a model: authoring.md
  - The model format: model-format.md
  - Composed models and networks: composition.md
  - Steady states and sweeps: analysis.md
  - Continuation and regime maps: continuation.md
  - Recordings: recordings.md
  - Robustness: robustness.md
  - Bad-input gallery: bad-input.md
  - Validation against the paper: validation.md
  - Performance: performance.md
  - How it works: architecture.md
  - Examples:
      - Frequency sweep: examples/frequency-sweep.md
      - Steady state and Floquet multipliers: examples/floquet.md
      - A model built in Python: examples/python-model.md
  - Reference:
      - Command line: reference/cli.md
      - Model file schema: reference/model-schema.md
      - Python API: reference/api.md
hooks:
  - docs/hooks.py
markdown_extensions:
  - admonition        # the notes of generated pages
  - md_in_html        # Markdown (tables) inside <details markdown="1">
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
exclude_docs: |
  hooks.py
  results/
