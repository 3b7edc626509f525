# The documentation site: `make docs` (mkdocs build --strict into site/); `pip install -e '.[docs]'`
site_name: auvctl
site_description: Compare AUV controllers on 3-D obstacle avoidance in ocean currents
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            extensions:
              - scripts/griffe_subpackages.py:OutsideSubpackages
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - User guide:
      - Install: install.md
      - Compare: compare.md
      - Results: results.md
      - Confirmatory protocol: protocol.md
      - Your own controller: controllers.md
      - Training: training.md
      - Tuning: tuning.md
      - Robustness: robustness.md
      - Ray clusters: cluster.md
      - ONNX: onnx.md
  - The paper: paper.md
  - Reference:
      - Vehicle model: model.md
      - Simulator: simulator.md
      - Environment: environment.md
      - Scenarios: scenarios.md
      - Currents: currents.md
      - Risk metrics: risk.md
      - Evaluation: evaluation.md
      - HDAO: hdao.md
      - RMPC: rmpc.md
      - C-APF-TD3: capf_td3.md
      - API: api.md
  - Research log: research-log.md
