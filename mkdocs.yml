# The documentation site: `make docs` builds it into site/. Strict, so that a broken link or a
# page missing from the navigation fails the build (tests/test_docs.py builds it too).
site_name: corner-tracking
site_description: A two-agent pursuit-evasion game around a convex corner, its optimal pursuer, and RL training against it.
docs_dir: docs
site_dir: site
strict: true
# Links to a heading that is not there fail too (MkDocs only notes them by default).
validation:
  links:
    anchors: warn
theme:
  name: material
  # No web font: the site makes no request outside itself.
  font: false
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  # docs/changelog.md includes the repository's CHANGELOG.md (paths from the repository root).
  - pymdownx.snippets:
      check_paths: true
nav:
  - Home: index.md
  - The environment: environment.md
  - The batched engine: batched.md
  - The planner and the value of the game: planner.md
  - Training: training.md
  - The benchmark and the shipped models: benchmark.md
  - Ray RLlib: rllib.md
  - Results and speeds: results.md
  - Contributing: contributing.md
  - Changelog: changelog.md
