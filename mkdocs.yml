site_name: islandkit
site_description: Procedural Voronoi islands exported as game-ready textures, region lists, GeoJSON, glTF and USD assets
docs_dir: docs
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
exclude_docs: |
  hooks/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: teal
      accent: amber

extra_css:
  - stylesheets/extra.css

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            extensions:
              - docs/hooks/griffe_docstrings.py:IslandkitDocstrings
            docstring_style: numpy
            preload_modules: [islandkit]
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: false
            separate_signature: true
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - Guide:
      - Install: guide/install.md
      - Your first island: guide/first-island.md
      - Presets: guide/presets.md
      - Config files: guide/config-files.md
      - Command line: guide/cli.md
      - From Python: guide/python.md
  - Formats:
      - Overview: formats/index.md
      - PNG, heightmaps, masks: formats/png.md
      - Terrain masks and layers: formats/masks.md
      - Map preview: formats/preview.md
      - Region list (JSON): formats/json.md
      - GeoJSON: formats/geojson.md
      - glTF: formats/gltf.md
      - USD and usdz: formats/usd.md
      - Scatter (vegetation, rocks): formats/scatter.md
      - OBJ, STL, PLY: formats/meshfiles.md
      - River splines: formats/rivers.md
      - 3D viewer page (html): formats/viewer.md
  - Engines:
      - Targets and recipes: engines/index.md
      - Engine outputs: engines/outputs.md
      - LOD tiles and navmesh: engines/lod-navmesh.md
  - Batch: batch.md
  - Terrain model:
      - The pipeline: terrain/index.md
      - Shapes and the uplift landscape: terrain/uplift.md
      - Rivers and lakes: terrain/hydrology.md
      - Climate and erosion: terrain/climate.md
      - Biomes: terrain/biomes.md
      - Geomorphic measures: terrain/metrics.md
  - Architecture:
      - Layers and declarations: architecture/index.md
      - A new stage or format: architecture/extending.md
      - Development: architecture/development.md
  - Reference:
      - Settings: reference/settings.md
      - Cell attributes: reference/attributes.md
      - Stages: reference/stages.md
      - Command line: reference/cli.md
  - API:
      - islandkit: api/islandkit.md
      - islandkit.settings: api/settings.md
      - islandkit.metrics: api/metrics.md
      - exporters: api/exporters.md
  - Benchmarks: benchmarks.md
  - Robustness and determinism: robustness.md
  - Changelog: changelog.md
