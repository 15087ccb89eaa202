site_name: slrs
site_description: Semi-lazy rearrangement planning with SPITE dynamic roadmaps, and a browser workbench to watch it work
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_root_heading: true
            show_root_full_path: false
            show_source: false
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            show_if_no_docstring: true
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - Command line: cli.md
  - The workbench: workbench.md
  - Lessons: lessons.md
  - Scene files: scene-files.md
  - Your own robot: robots.md
  - Shapes: shapes.md
  - Plan files: plan-files.md
  - Algorithms: algorithms.md
  - Benchmarks: benchmarks.md
  - Measured results: results.md
  - Architecture: architecture.md
  - API reference:
      - api/index.md
      - Scenes and shapes: api/scenes.md
      - Workspace and SPITE: api/workspace.md
      - Problems and the solver: api/solver.md
      - Events and statistics: api/events.md
      - Plan files: api/plans.md
      - Errors, progress and the command: api/errors.md
      - Drawing helpers: api/drawing.md
