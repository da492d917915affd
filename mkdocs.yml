# The documentation site: `make docs` builds it into site/, `make test` builds it strictly
# (tests/test_docs.py). Why these tools, and how the generated pages work: docs/README.md.
site_name: robot_placement
site_description: Where to mount a robot so that its moves take the least time (kinematic base placement on Pinocchio)
docs_dir: docs
site_dir: site
strict: true

# docs/README.md describes the site's sources and docs/hooks/ builds it; neither is a page.
exclude_docs: |
  README.md
  hooks/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.indexes
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo
      toggle: {icon: material/brightness-7, name: dark mode}
    - scheme: slate
      primary: indigo
      toggle: {icon: material/brightness-4, name: light mode}

# Every page must be reached from the nav and every link and anchor must resolve: with
# `strict: true` each of these warnings fails the build.
validation:
  omitted_files: warn
  not_found: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true
  - pymdownx.superfences

# MathJax 3 bundled with the site (docs/hooks/mathjax.py copies it from jrl-cmakemodules): formulas render offline
extra_javascript:
  - assets/mathjax-notebooks.js  # notebook pages: $...$ formulas (docs/assets/mathjax-notebooks.js)
  - assets/mathjax/tex-svg.js

extra:
  # The submodules that get an API page (docs/api/<name>.md, or a generated one when the module
  # exists and has no page yet, e.g. study). The same list is checked for missing docstrings.
  api_modules: &api_modules [ik, maps, optimize, views.plots, timing, views.viz, views.report, study, evaluation, robot]

hooks:
  - docs/hooks/site.py
  - docs/hooks/mathjax.py

plugins:
  - search
  - mkdocs-jupyter:
      include: ["*.ipynb"]
      # Not executed: tests/test_notebooks.py runs them, and the site shows the outputs as stored.
      # DOCS_EXECUTE_NOTEBOOKS=true make docs executes them for a site with outputs (slower).
      execute: !ENV [DOCS_EXECUTE_NOTEBOOKS, false]
      allow_errors: false
      include_source: true
      cache: false
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              # Our docstrings give types in the signature or in the text, not in Args: lines.
              warn_missing_types: false
              warn_unknown_params: true
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false
            filters: ["!^_"]
            heading_level: 2
            extensions:
              # A warning for every public function, class or method without a docstring in
              # robot_placement.__all__ and the API modules: with strict, the build fails.
              - docs/hooks/griffe_docstrings.py:
                  package: robot_placement
                  modules: *api_modules

nav:
  - Home: index.md
  - Theory: theory.md
  - Conventions: conventions.md
  - Guides:
      - Method, as implemented: method.md
      - The evaluation core: evaluation.md
      - Optimizing the base pose: optimize.md
      - "Robustness: a base a fitter can install": robustness.md
      - Free visiting order: order.md
      - Maps, plots and the meshcat view: visualization.md
      - Robots as users have them, and mounts: robots.md
      - Time models: time-models.md
      - Obstacles and collisions: collisions.md
      - Placement studies on Dask: study.md
  - Reference:
      - Task and data files: task-format.md
      - Importing CoBRA tasks: cobra.md
      - Command line: generated/cli.md
      - Reproduction of the paper: generated/reproduction.md
  - Examples: []
  - API:
      - robot_placement: api/index.md
