site_name: stressgrid + refdem
site_description: Average Cauchy stress of granular assemblies from DEM data, and a reference DEM engine
docs_dir: docs
site_dir: out/site
strict: true
theme:
  name: mkdocs
nav:
  - Home: index.md
  - Examples: examples.md
  - stressgrid:
      - The formulas: formulas.md
      - Coarse-graining: coarse-graining.md
      - File formats: formats.md
      - Command line: cli.md
      - Performance: performance.md
  - refdem:
      - The engine: refdem.md
      - Laboratory tests: lab-tests.md
  - The paper's study: reproduction.md
  - API reference:
      - stressgrid: api/stressgrid.md
      - refdem: api/refdem.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
