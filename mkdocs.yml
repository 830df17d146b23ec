# The documentation site: `make docs` builds it into site/ (git-ignored); `make test` builds it
# with --strict (tests/test_docs.py), so that a broken link or anchor, a page missing from the
# navigation or an API reference to a name that no longer exists fails the tests.
site_name: quarc
site_description: The QuARC benchmark and planners for instruction-following manipulation, on MuJoCo and a CPU
docs_dir: docs
site_dir: site
use_directory_urls: false   # pages work from file:// as well as from a server
strict: true

exclude_docs: |
  hooks/

hooks:
  - docs/hooks/reference.py

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

theme:
  name: material
  font: false          # no Google Fonts: the site is built and read offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow

extra:
  generator: false

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            show_signature_annotations: true
            separate_signature: false

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  - def_list
  - pymdownx.snippets:   # the worked plugin's files, included whole in extending.md
      base_path: [.]
      check_paths: true
  - pymdownx.tabbed:
      alternate_style: true

nav:
  - Home: index.md
  - Tutorials:
      - Getting started: getting-started.md
      - Evaluating a model: evaluating.md
      - Reproducing the paper's table: reproducing.md
  - Guides:
      - The benchmarks: benchmarks.md
      - Planners: planners.md
      - Robustness: robustness.md
      - The simulation: simulation.md
      - The web app: web.md
      - Scaling out: scaling.md
      - Extending quarc: extending.md
  - Reference:
      - Command line: reference/cli.md
      - File formats: reference/formats.md
      - Python API: reference/api.md
      - What is checked: inputs.md
      - Run folders and results: runs.md
      - How it is built: architecture.md
      - The world, its calibration and the judge: WORLD.md
  - Benchmarks of this implementation:
      - Current figures: speed.md
      - History of the measurements: PERFORMANCE.md
