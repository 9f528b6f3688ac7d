site_name: vias
site_description: >-
  Value Initialization and Adaptive Shaping: language-model critics that shape the Q-values of a
  Template-DQN agent in text household tasks
docs_dir: docs

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

# The results folders hold run data (configs, metrics, light copies) and generated HTML reports
# beside their pages: they are files to link to or download, not pages of the site.
# results/README.md is the folder's index on GitHub; results/index.md is the site's.
exclude_docs: |
  /results/README.md
  results/**/data/
  results/**/report.html
  results/**/*.csv
  results/**/*.jsonl

validation:
  links:
    not_found: warn
    # links to folders (a results folder, its data/) are left as they are
    unrecognized_links: info
    absolute_links: info
  omitted_files: info

nav:
  - Home: index.md
  - Guide:
      - Install: guide/install.md
      - Quickstart: guide/quickstart.md
      - Environments: guide/environments.md
      - Critics: guide/critics.md
      - Training: guide/training.md
      - Sweeps and reports: guide/sweeps-and-reports.md
      - Statistics: guide/statistics.md
      - Deployment: guide/deployment.md
      - Adding an environment: guide/adding-an-environment.md
      - Reproducing the paper: guide/reproducing.md
      - Devices: guide/devices.md
  - Methods:
      - Overview: methods/index.md
      - TDQN: methods/tdqn.md
      - TDQN+RS: methods/tdqn-rs.md
      - TDQN+VIS: methods/tdqn-vis.md
      - TDQN+VAS: methods/tdqn-vas.md
      - TDQN+VIAS: methods/tdqn-vias.md
      - LLM-greedy: methods/llm-greedy.md
  - Reference:
      - Command line: reference/cli.md
      - Configuration: reference/configuration.md
      - Errors: reference/errors.md
      - Reliability: reference/reliability.md
  - Results:
      - Overview: results/index.md
      - Paper grid: results/paper-grid.md
      - VIAS beside its halves: results/vias-halves.md
      - Held-out grid: results/heldout-grid.md
      - Critic quality: results/critic-quality.md
      - Quick job: results/quick-job.md
      - TextWorld: results/textworld.md
  - Design:
      - Overview: design/index.md
      - Learner: design/learner.md
      - Critic trust: design/critic-trust.md
      - Onset dip: design/onset-dip.md
      - Prefix-trie GRU: design/prefix-trie-gru.md
      - Run time: design/run-time.md
      - VIAS ablation: design/vias-ablation.md
  - Changelog: changelog.md
