"""Declarative node parameters: one spec gives descriptors, validation, YAML and settings.

In the spirit of generate_parameter_library, a node states its parameters once, as the
fields of a frozen dataclass::

    @dataclass(frozen=True)
    class Settings:
        rate: float = param(100.0, "Command rate [Hz].", scalar(1.0, 2000.0))
        gains: tuple[float, ...] = param([1.0] * 4, "Gains [N*m*s/rad].", vector(4, lo=0.0))


    PARAMETERS = ParameterSet(Settings, node="my_node")

and gets from :class:`ParameterSet`: the ROS defaults (lists for arrays), the check of
a change with the reason naming the parameter (:meth:`ParameterSet.validate`), the
typed frozen settings object the node reads (:meth:`ParameterSet.settings`), and the
``--params-file`` YAML with every description as a comment (:meth:`ParameterSet.yaml`).
:mod:`dock_common.node` declares them on an rclpy node (descriptors with the rules'
ranges) and refuses bad values: exit code 2 at start-up, ``successful=False`` with the
reason at run time. This module imports no rclpy.

Rules (:class:`Rule`): :func:`vector` (n finite values within bounds), :func:`scalar`
(a float range), :func:`at_least` (a lower bound alone), :func:`zero_or` (0 or a float
range), :func:`integer` (an integer range), :func:`one_of`, :func:`positive`,
:func:`empty_or`, :func:`below` (entry by entry below another parameter),
:func:`related` (any check that reads the other settings too) and :func:`custom` (any
check returning the reason or None), joined by :func:`every`. A
rule's range goes into the ParameterDescriptor, so ``ros2 param describe`` shows it;
its constraint text (``additional_constraints``) is derived from the rule's own
arguments, so that it cannot say something else than the check does (a custom check
states its text beside itself).
"""

from __future__ import annotations

import dataclasses
import math
import textwrap
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import numpy as np

Check = Callable[[Any], str | None]
"""A validator: the reason why a value is refused, or None."""

S = TypeVar("S")
_KEY = "dock_param"


# --------------------------------------------------------------------------- rules
Joint = Callable[[Any, Any], str | None]
"""A validator that also reads the other settings: (value, settings) -> reason or None."""


@dataclass(frozen=True)
class Rule:
    """A validator with what a ParameterDescriptor can say about it.

    ``joint``: checks that read the other settings too (:func:`below`, :func:`related`),
    run by :meth:`ParameterSet.validate` on the settings after a change."""

    check: Check
    constraints: str = ""
    float_range: tuple[float, float] | None = None
    int_range: tuple[int, int] | None = None
    joint: tuple[Joint, ...] = ()

    def __call__(self, value: Any) -> str | None:
        return self.check(value)


def _bounds(lo: float | None, hi: float | None, strict_lo: bool) -> str:
    """The bounds of a rule as its text and its refusal say them (">= 0 and <= 5")."""
    parts = []
    if lo is not None:
        parts.append(f"{'>' if strict_lo else '>='} {lo:g}")
    if hi is not None:
        parts.append(f"<= {hi:g}")
    return " and ".join(parts)


def vector(
    n: int | None,
    lo: float | None = None,
    hi: float | None = None,
    *,
    strict_lo: bool = False,
    labels: str = "",
    constraints: str = "",
) -> Rule:
    """Exactly ``n`` finite values (any number when None), each ≥ lo (> lo with
    ``strict_lo``) and ≤ hi where given; ``labels`` names the entries in the reason.
    The constraint text says the same ("4 finite values > 0"); ``constraints`` adds to
    it what a joint rule of the parameter checks, e.g. :func:`below`."""

    def check(value: Any) -> str | None:
        v = list(value)
        if n is not None and len(v) != n:
            named = f" ({labels})" if labels else ""
            return f"needs exactly {n} values{named}, got {len(v)}"
        if not all(isinstance(x, int | float) and math.isfinite(x) for x in v):
            return f"values must be finite, got {v}"
        low = lo is not None and any(x < lo or (strict_lo and x == lo) for x in v)
        high = hi is not None and any(x > hi for x in v)
        if low or high:
            return f"values must be {_bounds(lo, hi, strict_lo)}, got {v}"
        return None

    count = f"{n} finite values" if n is not None else "finite values"
    bound = _bounds(lo, hi, strict_lo)
    text = count + (" " + bound if bound else "")
    return Rule(check, f"{text}; {constraints}" if constraints else text)


def scalar(lo: float, hi: float, *, strict_lo: bool = False) -> Rule:
    """A finite number in [lo, hi] ((lo, hi] with ``strict_lo``); the descriptor's range."""

    interval = f"{'(' if strict_lo else '['}{lo:g}, {hi:g}]"

    def check(value: Any) -> str | None:
        ok = (
            isinstance(value, int | float)
            and math.isfinite(value)
            and (value > lo if strict_lo else value >= lo)
            and value <= hi
        )
        return None if ok else f"must be in {interval}, got {value}"

    return Rule(check, f"a finite number in {interval}", float_range=(float(lo), float(hi)))


def at_least(lo: float, zero: str = "") -> Rule:
    """A finite number >= lo, no upper bound; ``zero`` says what 0 means (a request's
    "0: the default"). No descriptor range (it needs both ends)."""
    meaning = f" (0: {zero})" if zero else ""

    def check(value: Any) -> str | None:
        ok = (
            isinstance(value, int | float)
            and not isinstance(value, bool)
            and math.isfinite(value)
            and value >= lo
        )
        return None if ok else f"must be finite and >= {lo:g}{meaning}, got {value}"

    return Rule(check, f"a finite number >= {lo:g}{meaning}")


def zero_or(lo: float, hi: float, zero: str) -> Rule:
    """0 (meaning ``zero``, e.g. "off") or a finite number in [lo, hi] (lo > 0): for a
    rate or factor that a period is derived from, so that the period stays bounded.
    The descriptor's range is [0, hi]; the gap (0, lo) is refused by the check."""

    def check(value: Any) -> str | None:
        ok = (
            isinstance(value, int | float)
            and math.isfinite(value)
            and (value == 0 or lo <= value <= hi)
        )
        return None if ok else f"must be 0 ({zero}) or in [{lo:g}, {hi:g}], got {value}"

    return Rule(check, f"0 ({zero}) or in [{lo:g}, {hi:g}]", float_range=(0.0, float(hi)))


def integer(lo: int, hi: int) -> Rule:
    """An integer in [lo, hi]; the descriptor's integer range (step 1)."""

    def check(value: Any) -> str | None:
        ok = isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi
        return None if ok else f"must be in [{lo}, {hi}], got {value}"

    return Rule(check, f"an integer in [{lo}, {hi}]", int_range=(int(lo), int(hi)))


def one_of(*choices: str) -> Rule:
    """One of the given strings."""

    def check(value: Any) -> str | None:
        return None if value in choices else f"must be one of {list(choices)}, got {value!r}"

    return Rule(check, "one of " + ", ".join(choices))


def positive() -> Rule:
    """A number > 0 (no upper bound)."""

    def check(value: Any) -> str | None:
        ok = isinstance(value, int | float) and math.isfinite(value) and value > 0
        return None if ok else "must be > 0"

    return Rule(check, "> 0")


def custom(check: Check, constraints: str = "") -> Rule:
    """Any check: ``check(value)`` returns the reason for refusing, or None."""
    return Rule(check, constraints)


def empty_or(rule: Rule) -> Rule:
    """No value at all (a request's "empty: the default"), or what ``rule`` accepts."""

    def check(value: Any) -> str | None:
        return None if len(list(value)) == 0 else rule(value)

    return Rule(check, f"empty or {rule.constraints}", joint=rule.joint)


def _no_check(value: Any) -> str | None:
    return None


def related(check: Joint, constraints: str) -> Rule:
    """A check that reads the other settings: ``check(value, settings)`` returns the
    reason for refusing, or None (run on the settings after a change)."""
    return Rule(_no_check, constraints, joint=(check,))


def below(other: str) -> Rule:
    """Every entry below the same entry of the parameter ``other`` (same length)."""

    def check(value: Any, settings: Any) -> str | None:
        limit = list(getattr(settings, other))
        v = list(value)
        if len(v) == len(limit) and all(a < b for a, b in zip(v, limit, strict=True)):
            return None
        return f"values must be below {other} ({limit}) entry by entry, got {v}"

    return related(check, f"below {other} entry by entry")


def every(*rules: Rule) -> Rule:
    """All the rules, in order; the first reason wins. Ranges from the rules that have
    one; the constraint texts and the joint checks of all."""

    def check(value: Any) -> str | None:
        for rule in rules:
            problem = rule(value)
            if problem is not None:
                return problem
        return None

    floats = next((r.float_range for r in rules if r.float_range is not None), None)
    ints = next((r.int_range for r in rules if r.int_range is not None), None)
    text = "; ".join(r.constraints for r in rules if r.constraints)
    joint = tuple(j for r in rules for j in r.joint)
    return Rule(check, text, floats, ints, joint)


# --------------------------------------------------------------------------- fields
@dataclass(frozen=True)
class ParamSpec:
    """One node parameter: name, ROS default, description, rule, read-only flag."""

    name: str
    default: Any  # ROS form: bool, int, float, str or a list of one of them
    description: str
    rule: Rule | None = None
    read_only: bool = False

    def check(self, value: Any) -> str | None:
        """Why ``value`` is refused, or None."""
        return None if self.rule is None else self.rule(value)

    @property
    def constraints(self) -> str:
        return "" if self.rule is None else self.rule.constraints


@dataclass(frozen=True)
class _Info:
    default: Any
    description: str
    rule: Rule | None
    read_only: bool


def param(
    default: Any, description: str, rule: Rule | None = None, *, read_only: bool = False
) -> Any:
    """A settings field that is a node parameter (use as the dataclass field's default).

    ``default`` is the ROS value (a list for an array parameter); the settings object
    holds arrays as tuples.
    """
    info = _Info(default, description, rule, read_only)
    return dataclasses.field(default=_frozen(default), metadata={_KEY: info})


def _frozen(value: Any) -> Any:
    if isinstance(value, list | tuple) or (hasattr(value, "tolist") and not isinstance(value, str)):
        return tuple(value.tolist() if hasattr(value, "tolist") else value)
    return value


def floats(values: Any) -> list[float]:
    """Any array-like as a flat list of floats (the form of a double-array parameter)."""
    return [float(x) for x in np.asarray(values, dtype=float).reshape(-1)]


# --------------------------------------------------------------------------- the set
class ParameterSet(Generic[S]):
    """The parameters of one node, from the fields of a frozen dataclass (module doc).

    ``check`` is a whole-set check on the settings after a change (for rules that join
    several parameters); it returns the reason, which names the parameters, or None.
    """

    def __init__(
        self,
        settings_type: type[S],
        *,
        node: str,
        check: Callable[[S], str | None] | None = None,
        yaml_header: Iterable[str] = (),
    ) -> None:
        specs = []
        for f in dataclasses.fields(settings_type):  # type: ignore[arg-type]
            info = f.metadata.get(_KEY)
            if info is None:
                raise TypeError(f"{settings_type.__name__}.{f.name} is not declared with param()")
            specs.append(
                ParamSpec(f.name, info.default, info.description, info.rule, info.read_only)
            )
        self.settings_type = settings_type
        self.node = node
        self.specs: tuple[ParamSpec, ...] = tuple(specs)
        self.by_name: dict[str, ParamSpec] = {p.name: p for p in specs}
        self._check = check
        self._yaml_header = tuple(yaml_header)

    def __iter__(self) -> Iterator[ParamSpec]:
        return iter(self.specs)

    def __contains__(self, name: object) -> bool:
        return name in self.by_name

    def defaults(self) -> dict[str, Any]:
        """Name → ROS default of every parameter."""
        return {p.name: p.default for p in self.specs}

    def values(self, settings: S) -> dict[str, Any]:
        """Name → value of a settings object (arrays as tuples)."""
        return {p.name: getattr(settings, p.name) for p in self.specs}

    def settings(self, values: Mapping[str, Any] | None = None) -> S:
        """The frozen settings object: the defaults, overridden by ``values`` (unknown
        names such as ``use_sim_time`` are ignored). Not validated: see validate()."""
        merged = {p.name: _frozen(p.default) for p in self.specs}
        merged.update({k: _frozen(v) for k, v in (values or {}).items() if k in self.by_name})
        return self.settings_type(**merged)

    def replace(self, settings: S, changed: Mapping[str, Any]) -> S:
        """A copy of ``settings`` with the ``changed`` values (unknown names ignored)."""
        known = {k: _frozen(v) for k, v in changed.items() if k in self.by_name}
        return dataclasses.replace(settings, **known)  # type: ignore[type-var]

    def validate(self, changed: Mapping[str, Any], current: S | None = None) -> str | None:
        """Why ``changed`` cannot be applied on top of ``current`` (the defaults when
        None): "name: reason", or None. Unknown names (rclpy's own) are not checked."""
        for name, value in changed.items():
            spec = self.by_name.get(name)
            if spec is None:
                continue
            problem = spec.check(value)
            if problem is not None:
                return f"{name}: {problem}"
        base = self.settings() if current is None else current
        after = self.replace(base, changed)
        for spec in self.specs:
            for joint in () if spec.rule is None else spec.rule.joint:
                problem = joint(getattr(after, spec.name), after)
                if problem is not None:
                    return f"{spec.name}: {problem}"
        if self._check is None:
            return None
        try:
            return self._check(after)
        except ValueError as err:
            return str(err)

    def yaml(self) -> str:
        """The ``--params-file`` YAML of the defaults, each description as a comment."""
        lines = [f"# {line}" for line in self._yaml_header]
        lines += [f"{self.node}:", "  ros__parameters:"]
        for p in self.specs:
            lines.extend(f"    # {line}" for line in textwrap.wrap(p.description, 90))
            lines.append(f"    {p.name}: {yaml_value(p.default)}")
        return "\n".join(lines) + "\n"


def yaml_value(value: Any) -> str:
    """A parameter value as YAML 1.1 that reads back with the same type (floats keep a
    '.', so "1e-06" is not read as a string)."""
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        text = repr(value)
        mantissa, _, exponent = text.partition("e")
        if "." not in mantissa and mantissa.lstrip("-").isdigit():
            mantissa += ".0"
        return mantissa + ("e" + exponent if exponent else "")
    return "[" + ", ".join(yaml_value(v) for v in value) + "]"
