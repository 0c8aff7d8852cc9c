import dataclasses
from typing import Literal

import pytest

from forcelfd.errors import ConfigError
from forcelfd.params import describe, param, validate


@dataclasses.dataclass
class Inner:
    mass_kg: float = param(0.2, gt=0, unit="kg")


@dataclasses.dataclass
class Schema:
    k: int | Literal["bic"] = param(4, ge=1)
    gain: float = param(1.0, ge=0, le=10)
    mode: Literal["designer", "auto"] = param("designer")
    flag: bool = param(False)
    sizes: list[int] = param([1, 2], ge=1)
    inner: Inner = dataclasses.field(default_factory=Inner)


def test_defaults_and_widening():
    s = validate(Schema, {"gain": 3})
    assert s.gain == 3.0 and isinstance(s.gain, float)
    assert s.k == 4 and s.inner.mass_kg == 0.2


def test_union_with_literal():
    assert validate(Schema, {"k": "bic"}).k == "bic"
    with pytest.raises(ConfigError, match=r"learner\.k: got 'aic'"):
        validate(Schema, {"k": "aic"}, path="learner")


@pytest.mark.parametrize("values, pattern", [
    ({"gian": 1.0}, r"m\.gian: unknown parameter\. Did you mean 'gain'\? Accepted parameters: k, gain"),
    ({"gain": -1}, r"m\.gain: got -1\.0, expected a value in \[0, 10\]"),
    ({"gain": float("nan")}, r"m\.gain: got nan"),
    ({"gain": "high"}, r"m\.gain: got 'high' \(str\), expected float"),
    ({"k": 0}, r"m\.k: got 0, expected a value in \[1, inf\)"),
    ({"k": True}, r"m\.k: got True \(bool\)"),
    ({"flag": 1}, r"m\.flag: got 1 \(int\), expected bool"),
    ({"mode": "manual"}, r"m\.mode: got 'manual' \(str\), expected 'designer' \| 'auto'"),
    ({"sizes": [1, 0]}, r"m\.sizes: got \[1, 0\], expected a value in \[1, inf\)"),
    ({"inner": {"mass_kg": -0.1}}, r"m\.inner\.mass_kg: got -0\.1 kg, expected a value in \(0, inf\) kg"),
    ({"inner": {"masss_kg": 1}}, r"m\.inner\.masss_kg: unknown parameter\. Did you mean 'mass_kg'"),
])
def test_errors_name_key_value_and_range(values, pattern):
    with pytest.raises(ConfigError, match=pattern):
        validate(Schema, values, path="m")


def test_describe_reports_units_and_ranges():
    info = {p.name: p for p in describe(Inner)}
    assert info["mass_kg"].unit == "kg" and info["mass_kg"].range_text() == "(0, inf)"


def test_list_default_not_shared():
    a, b = Schema(), Schema()
    a.sizes.append(3)
    assert b.sizes == [1, 2]
