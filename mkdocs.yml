# The documentation site: the pages in docs/, the API reference among them (docs/reference/*.md,
# Markdown written from the docstrings by `python scripts/api_reference.py`, so that it reads on
# GitHub too; tests/test_api_reference.py checks it is up to date). Build the site with
# `pip install -e '.[docs]' && mkdocs build --strict` (.ci/run does, so a broken link fails CI);
# `mkdocs serve` shows it at http://127.0.0.1:8000.
site_name: mjconsensus
site_description: Consensus of high-order integrator agents under switching directed topology, with a MuJoCo demo
docs_dir: docs
theme:
  name: mkdocs
  highlightjs: false  # no script from a CDN: the site works offline
nav:
  - Home: index.md
  - Command line: command-line.md
  - Watching a run as it happens: live-viewing.md
  - Scenario files: scenario-files.md
  - Python API: python-api.md
  - MuJoCo model and controllers: mujoco.md
  - Your own controller: controllers.md
  - MuJoCo against the reference: mujoco-vs-reference.md
  - "Robots: sensors, observers, networks, physics": robots.md
  - Environments and the interactive viewer: environments.md
  - How we read the paper: paper.md
  - Performance: performance.md
  - Sweeps: sweeps.md
  - Errors, signals and outputs: promises.md
  - Tests: testing.md
  - Architecture: architecture.md
  - API reference:
      - Public API (mjconsensus): reference/public.md
      - theory: reference/theory.md
      - scenarios: reference/scenarios.md
      - simulation: reference/simulation.md
      - env: reference/env.md
      - outputs: reference/outputs.md
      - studies: reference/studies.md
validation:
  # tests/test_docs.py checks every link against the repository (pages may link to ../examples/,
  # which the site does not hold) and that nav and docs/index.md list every page; the build
  # itself fails on a broken API reference, a broken anchor or a nav entry with no page.
  nav:
    omitted_files: info
    not_found: warn
  links:
    not_found: info
    anchors: warn
    unrecognized_links: info
plugins:
  - search
