site_name: auv_envs
site_description: >-
  Multi-AUV formation control for underwater pipeline inspection: a batched simulator,
  Gymnasium/PettingZoo environments, the analytic leader-follower controller and RL baselines.
docs_dir: docs
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
hooks:
  # links to repository files outside docs/ (configs, sources): see the hook's docstring
  - .ci/mkdocs_hooks.py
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
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            docstring_options:
              # the docstrings name the types in words; signatures carry the hints
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            members_order: source
            heading_level: 2
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting_started.md
  - Using the package:
      - Environments: environments.md
      - Physical by construction: physics.md
      - The paper reproduced: paper_reproduction.md
      - Beyond the paper: beyond_the_paper.md
      - Training: training.md
      - Benchmark: benchmark.md
      - Throughput: throughput.md
      - TorchRL and BenchMARL: torchrl.md
      - RLlib: rllib.md
  - Reference:
      - The method as implemented: method.md
      - Conventions: conventions.md
      - Vehicle parameters: vehicle_parameters.md
      - Acoustic modems: acoustic_modem.md
      - Coverage: coverage.md
      - Design: design.md
      - Layers: architecture.md
      - Baselines: baselines.md
      - Learned agents: learning.md
  - API:
      - Environments: api/envs.md
      - Simulator and config: api/core.md
      - Control laws: api/control.md
      - Policies: api/agents.md
  - Changelog: changelog.md
