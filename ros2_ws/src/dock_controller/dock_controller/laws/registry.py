"""The control-law registry: what a law is and how the compiled controller calls it.

A control law is one module that calls :func:`register` once per mode with a
:class:`ControlLaw`: its name (the ``mode`` setting), a one-line summary (the help of
``mode`` in controller_node and every ``dock`` command), its compiled kernel and how it
fills the packed parameter array. The built-in laws are the modules of this package
(:mod:`dock_controller.laws`); a law of another distribution registers itself through
the entry point group :data:`ENTRY_POINT_GROUP` (docs/controller.md, "A new control law").

The kernel: a numba function compiled with :data:`dock_controller.controller_kernel.
LAW_SIGNATURE`, ``kernel(par, q, qd, carrier, out)``, all (N_PAR,) or (4,) float64
arrays: the packed parameters, the joint positions and rates of the rate estimate and
the carrier (parent body) rates (dock_controller.control_laws module docstring), and
``out`` the four damping coefficients it asks for, which the controller clips to the MR
range. The compiled controller receives it as a first-class function
(:class:`CompiledLaw`, numba's wrapper-address protocol): every law has the same
numba type, so the controller and the fused closed loop are compiled (and cached) once
for all laws, and a new law compiles only itself (docs/controller.md, measured cost).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import TYPE_CHECKING, Any

import numpy as np
from numba.core import types
from numba.core.registry import CPUDispatcher
from numba.experimental.function_type import _get_wrapper_address

from dock_controller.controller_kernel import LAW_SIGNATURE

if TYPE_CHECKING:
    from dock_controller.control_laws import LawParameters

#: The entry point group through which another distribution adds control laws: each
#: entry point names a module that registers its laws when imported.
ENTRY_POINT_GROUP = "dock_controller.laws"

#: Packs a law's own parameters: (par (N_PAR,) in/out, mode name, the LawParameters).
Pack = Callable[[np.ndarray, str, "LawParameters"], None]


class CompiledLaw(types.WrapperAddressProtocol):
    """A law kernel as numba's first-class function of :data:`LAW_SIGNATURE`.

    Every CompiledLaw has the type ``FunctionType(LAW_SIGNATURE)``, so a kernel that
    takes one is specialised once for all laws. The address of the compiled kernel is
    looked up in the process that calls it (a pickled CompiledLaw is its mode name)."""

    def __init__(self, name: str, kernel: CPUDispatcher) -> None:
        self.name = name
        self.kernel = kernel
        self._address = 0

    def __wrapper_address__(self) -> int:
        if not self._address:
            self._address = _get_wrapper_address(self.kernel, LAW_SIGNATURE)
        return self._address

    def signature(self) -> Any:
        return LAW_SIGNATURE

    def __reduce__(self) -> tuple[Any, ...]:
        return (compiled, (self.name,))


@dataclass(frozen=True)
class ControlLaw:
    """One registered control mode.

    Attributes:
        name: the ``mode`` setting that selects it.
        summary: one line for the help of ``mode`` (with its source, e.g. "Karnopp 1974").
        kernel: the compiled law (numba, :data:`LAW_SIGNATURE`).
        pack: writes what the kernel reads besides the common slots (None: nothing);
            the common slots, written for every law by control_laws.pack_law: the MR
            range V_C_OFF, V_C_MAX, the passive coefficients V_PASSIVE and the gains
            V_SKYHOOK, V_GROUNDHOOK.
        passive: a passive preset: the law's damping also in STANDBY and BUFFERING
            (a semi-active law gets the off-state there, capture_sequence).
        base_rate: the law reads the carrier rates (the base angular rate is then
            subscribed to and buffered, controller_node ``use_base_rate``).
    """

    name: str
    summary: str
    kernel: CPUDispatcher
    pack: Pack | None = None
    passive: bool = False
    base_rate: bool = False
    compiled: CompiledLaw = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"control law name must be an identifier, got {self.name!r}")
        if LAW_SIGNATURE.args not in getattr(self.kernel, "signatures", ()):
            raise TypeError(
                f"control law {self.name!r}: kernel must be compiled with "
                "controller_kernel.LAW_SIGNATURE (@njit(LAW_SIGNATURE, cache=True))"
            )
        object.__setattr__(self, "compiled", CompiledLaw(self.name, self.kernel))


_REGISTRY: dict[str, ControlLaw] = {}
_PLUGINS_LOADED = False


def register(law: ControlLaw) -> ControlLaw:
    """Add a control law (one call per mode, at the import of its module)."""
    if law.name in _REGISTRY and _REGISTRY[law.name] is not law:
        raise ValueError(f"control law {law.name!r} is registered twice")
    _REGISTRY[law.name] = law
    return law


def load_plugins() -> None:
    """Import the modules of the :data:`ENTRY_POINT_GROUP` entry points (once)."""
    global _PLUGINS_LOADED
    if _PLUGINS_LOADED:
        return
    _PLUGINS_LOADED = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        ep.load()


def names() -> tuple[str, ...]:
    """The registered modes: the built-in ones in their order, then the plug-ins'."""
    return tuple(_REGISTRY)


def get(name: str) -> ControlLaw:
    """The law of mode ``name``; ValueError naming ``mode`` if none is registered."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(
            f"mode: unknown mode {name!r}; expected one of {list(_REGISTRY)}"
        ) from None


def compiled(name: str) -> CompiledLaw:
    """The compiled law of mode ``name`` (what the controller kernels take)."""
    return get(name).compiled


def help_text() -> str:
    """The modes and their summaries, for the help of ``mode``: "a (x) | b (y) | ..."."""
    return " | ".join(f"{law.name} ({law.summary})" for law in _REGISTRY.values())
