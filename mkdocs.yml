# The documentation site: `python -m mkdocs build --strict` (tests/test_docs.py builds it in CI, so a
# broken page link, anchor or API reference fails the tests). `python -m mkdocs serve` to read it.
site_name: spiking-attitude
site_description: Flight attitude and rotation rate from a downward event camera alone, no IMU.
docs_dir: docs
theme:
  name: readthedocs
  navigation_depth: 3
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
exclude_docs: |
  /hooks.py
  /img/*.py
# Pages that other branches add slot into the nav when their file exists (docs/hooks.py).
hooks:
  - docs/hooks.py
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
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
            show_source: false
            show_root_heading: true
            show_root_toc_entry: false
            members_order: source
            heading_level: 2
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            filters: ["!^_"]
nav:
  - Home: index.md
  - Events and formats: events.md
  - Simulator:
      - Simulator: simulator.md
  - Spiking neurons: neurons.md
  - Estimators and training:
      - Estimators and training: estimators.md
  - Evaluation: evaluation.md
  - Analysis and deployment:
      - Analysis and deployment: deployment.md
  - Results: results.md
  - Development:
      - Development: development.md
      - Conventions and interfaces: CONVENTIONS.md
  - API reference:
      - Events and recordings: api/events.md
      - Sequence datasets: api/data.md
      - Simulator: api/sim.md
      - Spiking neurons: api/neuron_models.md
      - Models: api/models.md
      - Training and checkpoints: api/train.md
      - Evaluation: api/evaluate.md
      - Analysis: api/analysis.md
      - Deployment: api/deployment.md
      - Errors: api/errors.md
  - Log:
      - "2026-12-17: estimators and training": log/2026-12-17-estimators-training.md
      - "2026-12-18: the paper-scale GPU run, prepared on the CPU": log/2026-12-18-gpu.md
      - "2026-12-22: the CPU recipe and the reshipped estimators": log/2026-12-22-recipe.md
      - "2026-12-22: closed loop with the 2026-12-17 vision": log/2026-12-22-closed-loop.md
      - "2026-12-23: the warm-start recipe on 30 minutes of flight": log/2026-12-23-recipe.md
      - "2026-12-23: simulator (torch path, compile time)": log/2026-12-23-simulator.md
      - "2026-12-23 (evening): flying in more places; a longer speck_ann": log/2026-12-23-variety.md
      - "2026-12-23 (night): speck shipped, bias ticks, the polarity flip": log/2026-12-23-night.md
      - "2026-12-24: long vision_snn runs at the CPU recipe's peak; vision_snn reshipped": log/2026-12-24-long-vision-snn.md
      - "2026-12-25: a second cycle for vision_snn (reshipped); the CPU recipe plus one change": log/2026-12-25-vision-snn-second-cycle.md
      - "2026-12-25, later: a third cycle for vision_snn (reshipped); the network comparison begun": log/2026-12-25-network-comparison.md
      - "2026-12-25, third session: the field-of-view study; seed rows; per-tile render rates measured": log/2026-12-25-field-of-view.md
      - "2026-12-25, fourth session: three seeds for the network comparison; the crop without memory's third": log/2026-12-25-seeds.md
      - "2026-12-25, fifth session: the resolution study begun (half against quarter, 3000 steps)": log/2026-12-25-resolution.md
