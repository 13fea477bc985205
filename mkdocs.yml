site_name: shimmylab
site_description: Aircraft nose-landing-gear shimmy — model, simulation, stability and bifurcation analysis
docs_dir: docs
site_dir: site
theme:
  name: readthedocs
  highlightjs: false
  include_search_page: false
  search_index_only: false
use_directory_urls: false
strict: true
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
nav:
  - Home: index.md
  - User guide: guide.md
  - Model catalogue: models.md
  - Write your own gear model: own-model.md
  - Theory: theory.md
  - Results and their vocabulary: results.md
  - Examples: examples.md
  - Design notes: design.md
  - Validation: validation.md
  - API reference: api.md
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: false
            heading_level: 3
