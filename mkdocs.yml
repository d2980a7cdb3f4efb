# The user guide: plain Markdown pages in docs/, readable on GitHub as they are.
# Build: `make docs` (mkdocs build --strict -d site).
site_name: mtimdp
site_description: Data-driven interval MDP abstractions and certified controllers for stochastic linear systems
docs_dir: docs
site_dir: site
theme:
  name: mkdocs
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
nav:
  - Home: index.md
  - Install: install.md
  - Tutorial: tutorial.md
  - Commands: cli.md
  - Configuration reference: configuration.md
  - Tasks: tasks.md
  - Under-actuated systems: underactuated.md
  - Uncertain and nonlinear systems: uncertain.md
  - Solvers and file formats: solvers.md
  - The controller and the Python API: controller.md
  - Batch runs, sweeps and clusters: batch.md
  - Reproducing the paper: paper.md
  - Benchmarks: benchmarks.md
  - Design: design.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
