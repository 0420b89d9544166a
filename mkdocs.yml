site_name: gpsg-viz
site_description: >-
  Replay GPS + G-sensor car-navigation logs, re-run the thesis speed-correction method,
  and write every intermediate to a Rerun recording.
# under build/, which git ignores; CI builds into a temporary folder instead
site_dir: build/site
docs_dir: docs

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: Light mode

# with --strict, a link to a missing page or anchor fails the build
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

plugins:
  - search
  # the Python API's reference (docs/guide/api.md), from the docstrings of gpsg_viz/api/
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              returns_multiple_items: false  # a Returns paragraph is one value
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      # the native format's specification is recordings/README.md, included as it is
      base_path: ["."]
      check_paths: true

nav:
  - Home: index.md
  - Guides:
      - Replay and read a recording: guide/replay.md
      - Compare methods: guide/compare.md
      - A fleet of logs: guide/fleet.md
      - The Python API: guide/api.md
  - Reference:
      - Views and entities: reference/views.md
      - Options: reference/options.md
      - Exit codes and faults: reference/exit-contract.md
      - JSON documents: reference/json.md
      - Formats: reference/formats.md
      - The native log format: reference/native-format.md
      - The method: reference/method.md
  - Benchmarks:
      - The scripts and their figures: benchmarks/index.md
      - Device matrix: device_matrix.md
  - Development: development.md
