"""The control laws, one module each, registered at import (:mod:`.registry`).

Importing this package registers the built-in laws in the order of the ``mode``
choices (passive presets, skyhook, groundhook, balance, lyapunov) and then the laws of
the ``dock_controller.laws`` entry points of installed distributions.
"""

from importlib import import_module

from dock_controller.laws.registry import (
    ENTRY_POINT_GROUP,
    LAW_SLOTS,
    CompiledLaw,
    ControlLaw,
    LawParameter,
    compiled,
    get,
    help_text,
    load_plugins,
    names,
    parameters,
    register,
)

__all__ = [
    "ENTRY_POINT_GROUP",
    "LAW_SLOTS",
    "CompiledLaw",
    "ControlLaw",
    "LawParameter",
    "compiled",
    "get",
    "help_text",
    "load_plugins",
    "names",
    "parameters",
    "register",
]

#: The built-in law modules, in the order of the ``mode`` choices.
BUILTIN = ("passive", "skyhook", "groundhook", "balance", "lyapunov")

for _module in BUILTIN:
    import_module(f"{__name__}.{_module}")
load_plugins()
