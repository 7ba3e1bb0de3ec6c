"""The control-law registry: what a law is and how the compiled controller calls it.

A control law is one module that calls :func:`register` once per mode with a
:class:`ControlLaw`: its name (the ``mode`` setting), a one-line summary (the help of
``mode`` in controller_node and every ``dock`` command), its compiled kernel, its own
parameters (:class:`LawParameter`: each becomes a controller_node parameter and a
ControllerSettings field, with its description and rule, and an attribute of the
LawParameters the law packs from) and how it fills the packed parameter array. The
built-in laws are the modules of this package (:mod:`dock_controller.laws`); a law of
another distribution registers itself through the entry point group
:data:`ENTRY_POINT_GROUP` (docs/controller.md, "A new control law").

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

from dock_common.params import Rule
from dock_controller import controller_kernel as K
from dock_controller.controller_kernel import LAW_SIGNATURE

if TYPE_CHECKING:
    from dock_controller.control_laws import LawParameters

#: The entry point group through which another distribution adds control laws: each
#: entry point names a module that registers its laws when imported.
ENTRY_POINT_GROUP = "dock_controller.laws"

#: The slots of the packed parameter array that belong to the running mode's law
#: (V_PASSIVE .. V_P22 + 4 of controller_kernel: 20 values); a law of another
#: distribution packs its own parameters there.
LAW_SLOTS = slice(K.V_PASSIVE, K.V_P22 + 4)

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
class LawParameter:
    """A parameter that a control law declares: a controller_node parameter (and
    ControllerSettings field) of the same name, whatever the mode, that the law's
    ``pack`` reads as an attribute of the LawParameters.

    Attributes:
        name: the parameter's name (an identifier, unique among controller_node's).
        default: its ROS default (a list for an array, a float, an int, a bool, a str);
            None when ``critical_multiple`` gives it.
        description: its description (units; ``ros2 param describe``, the YAML).
        rule: its check (dock_common.params: ranges and constraint text); None: any
            value of the default's type.
        critical_multiple: the default is this times the critical damping 2·sqrt(K·I)
            of the mechanism's linearised joints inside its MR range (4 values; with a
            ``mechanism_file``, the file's, as controller_settings.MECHANISM_DEFAULTS).
        mr_range: the values are damping coefficients that must lie inside the MR
            dampers' range of ``mechanism_file``.
        mechanism_default: the default for a mechanism (dock_sim.description.Mechanism
            -> the ROS value); ``default`` is then the paper's, and with a
            ``mechanism_file`` the file's applies (controller_settings.MECHANISM_DEFAULTS).

    A lock strategy declares its parameters the same way (dock_controller.lock_strategies).
    """

    name: str
    default: Any
    description: str
    rule: Rule | None = None
    critical_multiple: float | None = None
    mr_range: bool = False
    mechanism_default: Callable[[Any], Any] | None = None

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"law parameter name must be an identifier, got {self.name!r}")
        if (self.default is None) == (self.critical_multiple is None):
            raise ValueError(
                f"law parameter {self.name!r}: give a default or a critical_multiple, not both"
            )

    @property
    def annotation(self) -> Any:
        """The settings field's type (arrays as tuples, as dock_common.params holds them)."""
        if self.default is None or isinstance(self.default, list | tuple):
            return tuple[float, ...]
        return type(self.default)


@dataclass(frozen=True)
class ControlLaw:
    """One registered control mode.

    Attributes:
        name: the ``mode`` setting that selects it.
        summary: one line for the help of ``mode`` (with its source, e.g. "Karnopp 1974").
        kernel: the compiled law (numba, :data:`LAW_SIGNATURE`).
        pack: writes what the kernel reads besides the MR range (V_C_OFF, V_C_MAX,
            written for every law by control_laws.pack_law) from the LawParameters
            (None: nothing). The law slots of the packed array (:data:`LAW_SLOTS`) are
            the running mode's: only its kernel reads them.
        passive: a passive preset: the law's damping also in STANDBY and BUFFERING
            (a semi-active law gets the off-state there, capture_sequence).
        base_rate: the law reads the carrier rates (the base angular rate is then
            subscribed to and buffered, controller_node ``use_base_rate``).
        parameters: the law's own parameters (:class:`LawParameter`); two modes of one
            module may share one (the same object).
    """

    name: str
    summary: str
    kernel: CPUDispatcher
    pack: Pack | None = None
    passive: bool = False
    base_rate: bool = False
    parameters: tuple[LawParameter, ...] = ()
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


_PARAMETERS: dict[str, LawParameter] = {}


def register(law: ControlLaw) -> ControlLaw:
    """Add a control law (one call per mode, at the import of its module). ValueError
    for a second law of the same name or a parameter declared twice differently."""
    if law.name in _REGISTRY and _REGISTRY[law.name] is not law:
        raise ValueError(f"control law {law.name!r} is registered twice")
    for p in law.parameters:
        if p.name in _PARAMETERS and _PARAMETERS[p.name] != p:
            raise ValueError(
                f"control law {law.name!r}: parameter {p.name!r} is declared by another "
                "law already (share the one LawParameter)"
            )
    _REGISTRY[law.name] = law
    for p in law.parameters:
        _PARAMETERS.setdefault(p.name, p)
    return law


def parameters() -> tuple[LawParameter, ...]:
    """Every law's own parameters, in the order of registration (built-in laws first)."""
    return tuple(_PARAMETERS.values())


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
