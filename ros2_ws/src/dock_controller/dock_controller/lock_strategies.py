"""The lock-strategy registry: how the capture sequence engages the locks (pure).

A lock strategy is one module that calls :func:`register` with a :class:`LockStrategy`:
its name (the ``lock_strategy`` setting), a one-line summary (the help of
``lock_strategy`` in controller_node, ``dock tune --strategy``, the design variable)
and the code the compiled sequence runs it by (controller_kernel ``P_SWING``). The two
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


@dataclass(frozen=True)
class LockStrategy:
    """One registered lock strategy.

    Attributes:
        name: the ``lock_strategy`` setting that selects it.
        summary: its help text.
        code: the value of controller_kernel ``P_SWING`` the compiled sequence runs it by.
    """

    name: str
    summary: str
    code: float


_REGISTRY: dict[str, LockStrategy] = {}


def register(strategy: LockStrategy) -> LockStrategy:
    """Add a lock strategy (one call in its module, at import)."""
    if strategy.name in _REGISTRY and _REGISTRY[strategy.name] is not strategy:
        raise ValueError(f"lock strategy {strategy.name!r} is registered twice")
    _REGISTRY[strategy.name] = strategy
    return strategy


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
