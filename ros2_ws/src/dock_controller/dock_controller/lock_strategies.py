"""The lock-strategy registry: how the capture sequence engages the locks (pure).

A lock strategy is one module that calls :func:`register` with a :class:`LockStrategy`:
its name (the ``lock_strategy`` setting), a one-line summary (the help of
``lock_strategy`` in controller_node, ``dock tune --strategy``, the design variable),
the code the compiled sequence runs it by (controller_kernel ``P_SWING``) and its own
parameters (:data:`StrategyParameter`, the declaration a control law's parameters
have): each becomes a controller_node parameter and ControllerSettings field, after
``lock_strategy``, from the registry (:func:`parameters`). The two
strategies register in their modules: ``rate`` in
:mod:`dock_controller.capture_sequence`, ``swing`` in
:mod:`dock_controller.swing_capture`.

Unlike a control law (dock_controller.laws: a compiled kernel passed as a first-class
function), a strategy's steps are interleaved with the sequence's phases inside the
compiled state machine (controller_kernel.seq_enter, seq_step, seq_command,
wants_lock_feedback); a new strategy adds its branch there under a new code
(docs/controller.md, "Lock strategies").
"""

from __future__ import annotations

from dataclasses import dataclass

from dock_controller.laws.registry import LawParameter

#: A parameter a lock strategy declares: the same declaration as a control law's
#: (dock_controller.laws.LawParameter: name, default, description, rule, ...).
StrategyParameter = LawParameter


@dataclass(frozen=True)
class LockStrategy:
    """One registered lock strategy.

    Attributes:
        name: the ``lock_strategy`` setting that selects it.
        summary: its help text.
        code: the value of controller_kernel ``P_SWING`` the compiled sequence runs it by.
        parameters: its own parameters (:data:`StrategyParameter`).
    """

    name: str
    summary: str
    code: float
    parameters: tuple[LawParameter, ...] = ()


_REGISTRY: dict[str, LockStrategy] = {}
_PARAMETERS: dict[str, LawParameter] = {}


def register(strategy: LockStrategy) -> LockStrategy:
    """Add a lock strategy (one call in its module, at import). ValueError for a second
    strategy of the same name or a parameter declared twice differently."""
    if strategy.name in _REGISTRY and _REGISTRY[strategy.name] is not strategy:
        raise ValueError(f"lock strategy {strategy.name!r} is registered twice")
    for p in strategy.parameters:
        if p.name in _PARAMETERS and _PARAMETERS[p.name] != p:
            raise ValueError(
                f"lock strategy {strategy.name!r}: parameter {p.name!r} is declared already"
            )
    _REGISTRY[strategy.name] = strategy
    for p in strategy.parameters:
        _PARAMETERS.setdefault(p.name, p)
    return strategy


def parameters() -> tuple[LawParameter, ...]:
    """Every strategy's own parameters, in the order of registration."""
    return tuple(_PARAMETERS.values())


def names() -> tuple[str, ...]:
    """The registered strategies, by name (rate, swing)."""
    return tuple(sorted(_REGISTRY))


def get(name: str) -> LockStrategy:
    """The strategy ``name``; ValueError naming ``lock_strategy`` if none is."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(
            f"lock_strategy must be one of {', '.join(names())}, got {name!r}"
        ) from None


def help_text() -> str:
    """``name (summary) | ...`` of every strategy."""
    return " | ".join(f"{n} ({_REGISTRY[n].summary})" for n in names())
