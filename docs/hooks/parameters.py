"""mkdocs hook: the parameter tables of docs/ros-interfaces.md, from the nodes' own specs.

Each node declares its parameters once (:class:`dock_common.params.ParameterSet`); this hook
writes one table per node where the page has :data:`MARK`, when the site is built, so the
tables cannot disagree with what ``ros2 param describe`` shows. mkdocs loads it from
mkdocs.yml (``hooks:``); the folder is left out of the site (``exclude_docs``).
"""

from __future__ import annotations

import importlib
from typing import Any

from mkdocs.exceptions import PluginError

MARK = "<!-- parameter tables: written here by docs/hooks/parameters.py when the site is built -->"

#: (node, module that holds its PARAMETERS, the installed YAML of its defaults or "").
NODES: tuple[tuple[str, str, str], ...] = (
    ("sim_node", "dock_sim.sim_settings", "dock_sim/config/sim_node.yaml"),
    (
        "controller_node",
        "dock_controller.controller_settings",
        "dock_controller/config/controller_node.yaml",
    ),
    ("optimizer_node", "dock_controller.optimizer_node", ""),
    ("dock_recorder", "dock_bag.recorder_node", ""),
)


def _cell(text: str) -> str:
    """Text that stays inside one Markdown table cell."""
    return text.replace("|", "\\|").replace("\n", " ")


def constraints(spec: Any) -> str:
    """The rule's text, or else the range its ParameterDescriptor carries."""
    if spec.constraints:
        return spec.constraints
    rule = spec.rule
    if rule is not None and rule.int_range is not None:
        return f"{rule.int_range[0]} to {rule.int_range[1]}"
    if rule is not None and rule.float_range is not None:
        return f"{rule.float_range[0]:g} to {rule.float_range[1]:g}"
    return ""


def parameter_tables() -> str:
    """One Markdown table per node: name, default, constraints, description."""
    from dock_common.params import yaml_value

    parts = []
    for node, module, yaml_file in NODES:
        try:
            parameters = importlib.import_module(module).PARAMETERS
        except ImportError as err:
            raise PluginError(
                f"docs/hooks/parameters.py: cannot import {module} ({err}); "
                "build with `make docs`, or `source scripts/env.sh` first"
            ) from err
        source = f"`{module}`" + (f", defaults in `{yaml_file}`" if yaml_file else "")
        rows = [
            f"### {node}",
            "",
            f"Declared in {source}.",
            "",
            "| parameter | default | constraints | description |",
            "|---|---|---|---|",
        ]
        for spec in parameters:
            name = f"`{spec.name}`" + (" (read-only)" if spec.read_only else "")
            default = f"`{_cell(yaml_value(spec.default))}`"
            rule = f"| {_cell(constraints(spec))} | {_cell(spec.description)} |"
            rows.append(f"| {name} | {default} {rule}")
        parts.append("\n".join(rows))
    return "\n\n".join(parts)


def on_page_markdown(markdown: str, page: Any, **_: Any) -> str:
    """mkdocs event: put the tables where the page asks for them."""
    if MARK not in markdown:
        return markdown
    return markdown.replace(MARK, parameter_tables())
