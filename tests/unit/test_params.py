"""dock_common.params: the declarative parameter engine, without rclpy.

Checked against values written here by hand: each rule refuses what it must with a
reason naming the bound, the set names the parameter in the reason, runs the whole-set
check on the merged values, keeps arrays as tuples in a frozen settings object, and
writes YAML that PyYAML reads back to the same defaults and types.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import pytest
import yaml

from dock_common.params import (
    ParameterSet,
    custom,
    every,
    integer,
    one_of,
    param,
    positive,
    scalar,
    vector,
    yaml_value,
)


def test_vector_rule() -> None:
    rule = vector(4, lo=0.0, labels="a, b, c, d")
    assert rule([0.0, 1.0, 2.0, 3.0]) is None
    assert rule([1.0, 2.0]) == "needs exactly 4 values (a, b, c, d), got 2"
    assert "finite" in rule([1.0, math.nan, 0.0, 0.0])
    assert rule([-1.0, 0.0, 0.0, 0.0]) == "values must be >= 0, got [-1.0, 0.0, 0.0, 0.0]"
    strict = vector(2, lo=0.0, hi=5.0, strict_lo=True)
    assert strict([0.0, 1.0]) == "values must be > 0 and <= 5, got [0.0, 1.0]"
    assert strict([1.0, 6.0]) is not None and strict([1.0, 5.0]) is None
    assert vector(None, lo=0.0, strict_lo=True)([]) is None  # any length
    assert rule.float_range is None and rule.constraints == "4 finite values >= 0"


def test_scalar_integer_choice_and_custom_rules() -> None:
    s = scalar(1.0, 10.0)
    assert s(1.0) is None and s(10.0) is None
    assert s(0.5) == "must be in [1, 10], got 0.5"
    assert s(math.inf) is not None
    assert s.float_range == (1.0, 10.0)
    assert scalar(0.0, 1.0, strict_lo=True)(0.0) == "must be in (0, 1], got 0.0"
    i = integer(4, 2**32 - 1)
    assert i(4) is None and i(3) == "must be in [4, 4294967295], got 3"
    assert i.int_range == (4, 2**32 - 1)
    c = one_of("dopri5", "rk4")
    assert c("rk4") is None and c("euler") == "must be one of ['dopri5', 'rk4'], got 'euler'"
    assert positive()(0) == "must be > 0" and positive()(1e-9) is None
    even = custom(lambda v: None if v % 2 == 0 else "must be even", "even")
    assert even(3) == "must be even" and even.constraints == "even"
    both = every(scalar(0.0, 10.0), even)
    assert both(12.0) == "must be in [0, 10], got 12.0" and both(3.0) == "must be even"
    assert both.float_range == (0.0, 10.0)


@dataclass(frozen=True)
class _Settings:
    gains: tuple[float, ...] = param([1.0, 2.0], "Gains [N*m*s/rad].", vector(2, lo=0.0))
    rate: float = param(100.0, "Rate [Hz].", scalar(1.0, 1000.0))
    count: int = param(3, "How many.", integer(1, 10))
    mode: str = param("a", "Mode: 'a' or 'b'.", one_of("a", "b"))
    enabled: bool = param(True, "On or off.")
    low: float = param(1.0, "Below high.", scalar(0.0, 100.0))
    high: float = param(2.0, "Above low.", scalar(0.0, 100.0), read_only=True)


def _ordered(s: _Settings) -> str | None:
    return None if s.low < s.high else f"low/high: low {s.low} must be below high {s.high}"


SET = ParameterSet(_Settings, node="test_node", check=_ordered, yaml_header=("a header",))


def test_parameter_set_validates_and_builds_frozen_settings() -> None:
    assert SET.defaults() == {
        "gains": [1.0, 2.0],
        "rate": 100.0,
        "count": 3,
        "mode": "a",
        "enabled": True,
        "low": 1.0,
        "high": 2.0,
    }
    s = SET.settings()
    assert s.gains == (1.0, 2.0) and s.rate == 100.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.rate = 5.0  # type: ignore[misc]
    assert SET.validate({"rate": 0.0}) == "rate: must be in [1, 1000], got 0.0"
    assert SET.validate({"gains": [1.0]}, s).startswith("gains: needs exactly 2 values")
    assert SET.validate({"use_sim_time": True}, s) is None  # rclpy's own: not ours
    # the whole-set check sees the change merged into the current values
    assert SET.validate({"low": 3.0}, s) == "low/high: low 3.0 must be below high 2.0"
    t = SET.replace(s, {"low": 0.5, "gains": [3.0, 4.0]})
    assert (t.low, t.gains, s.low) == (0.5, (3.0, 4.0), 1.0)
    assert SET.by_name["high"].read_only and not SET.by_name["low"].read_only
    assert [p.name for p in SET] == list(SET.defaults())


def test_parameter_set_needs_param_fields() -> None:
    @dataclass(frozen=True)
    class Bad:
        x: int = 1

    with pytest.raises(TypeError, match="param"):
        ParameterSet(Bad, node="n")


def test_yaml_reads_back_with_the_same_values_and_types() -> None:
    text = SET.yaml()
    assert text.startswith("# a header\ntest_node:\n  ros__parameters:\n    # Gains")
    loaded = yaml.safe_load(text)["test_node"]["ros__parameters"]
    assert loaded == SET.defaults()
    assert [type(v) for v in loaded.values()] == [type(v) for v in SET.defaults().values()]
    for value in (1e-6, 1e20, -3.0, 0.1, 5, "it's", [1e-9, 2.0], False):
        assert yaml.safe_load(yaml_value(value)) == value
        assert type(yaml.safe_load(yaml_value(value))) is type(value)
