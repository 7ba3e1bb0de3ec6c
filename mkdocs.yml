# The documentation site of the dock suite: `make docs` builds it into site/ (git-ignored)
# with `mkdocs build --strict`, so a broken link, anchor or API reference fails the build.
site_name: dock
site_description: A bionic soft-docking mechanism for space capture, in ROS 2 Jazzy
docs_dir: docs
site_dir: site
strict: true
# The site is read from site/index.html as files too.
use_directory_urls: false

# The Python scripts and data beside the pages stay in the site as files (pages link them);
# the build hook is not part of it.
exclude_docs: |
  hooks/
  __pycache__/

hooks:
  - docs/hooks/parameters.py

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  not_found: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # The packages are ament_python packages: ros2_ws/src/<pkg>/<pkg>.
          paths:
            - ros2_ws/src/dock_common
            - ros2_ws/src/dock_bag
            - ros2_ws/src/dock_ros2cli
            - ros2_ws/src/dock_sim
            - ros2_ws/src/dock_controller
            - ros2_ws/src/dock_tools
            - ros2_ws/src/dock_foxglove
          options:
            docstring_style: google
            # Args entries such as "stiffness, damping: ..." name two parameters at once:
            # griffe reads them as one unknown name. They render as written.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_submodules: true
            show_source: false
            show_root_heading: true
            show_if_no_docstring: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - Tasks:
      - Simulate: simulate.md
      - Scenarios: scenarios.md
      - Capture and tune: capture-and-tune.md
      - controller_node: controller.md
      - Compiled tick: compiled-tick.md
      - Compiled controller: compiled-controller.md
      - Optimise: optimise.md
      - Campaigns and design: campaigns.md
      - Design for the capture rate: dock-design.md
      - Your mechanism: mechanism.md
      - Bags and reports: bags-and-reports.md
      - Foxglove: foxglove.md
  - Reference:
      - ROS interfaces: ros-interfaces.md
      - Limits on input: limits.md
      - Limits, round three: limits-round3.md
      - Limits on the command line, round three: limits-cli-round3.md
      - Speed: speed.md
      - Node pair speed: node-pair-speed.md
      - Tests, set-up and CI: testing.md
  - The model:
      - How the model works: model.md
      - Table 5 investigation: table5_investigation.md
      - Design: design.md
  - API reference:
      - api/index.md
      - dock_common: api/dock_common.md
      - dock_bag: api/dock_bag.md
      - dock_ros2cli: api/dock_ros2cli.md
      - dock_sim: api/dock_sim.md
      - dock_controller: api/dock_controller.md
      - dock_tools: api/dock_tools.md
      - dock_foxglove: api/dock_foxglove.md
