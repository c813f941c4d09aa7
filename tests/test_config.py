"""TOML -> dataclass validation: unknown keys, wrong types and range checks name the field."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from letac.config import atomic_write_text, dump_toml, from_mapping, load_toml, require, to_mapping
from letac.errors import ConfigError


@dataclass(frozen=True)
class Inner:
    gain: float = 1.0
    name: str = "x"
    mode: Literal["fast", "slow"] = "fast"
    counts: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        require(self.gain >= 0, f"gain must be >= 0, got {self.gain}")


@dataclass(frozen=True)
class Outer:
    rate_hz: float
    inner: Inner = field(default_factory=Inner)
    sizes: tuple[int, int] = (240, 320)
    label: str | None = None

    def __post_init__(self) -> None:
        require(self.rate_hz > 0, f"rate_hz must be > 0, got {self.rate_hz}")


def test_round_trip_through_toml(tmp_path):
    cfg = Outer(rate_hz=25.0, inner=Inner(gain=2.0), sizes=(224, 224))
    path = tmp_path / "c.toml"
    atomic_write_text(path, dump_toml(cfg))
    assert from_mapping(Outer, load_toml(path)) == cfg
    assert to_mapping(cfg)["inner"]["gain"] == 2.0


@pytest.mark.parametrize(
    ("data", "needle"),
    [
        ({"rate_hz": 1.0, "bogus": 1}, "unknown key 'bogus'"),
        ({"rate_hz": "fast"}, "config.rate_hz: expected a number"),
        ({"rate_hz": 1.0, "inner": {"gain": 1, "nme": "a"}}, "config.inner: unknown key 'nme'"),
        ({"rate_hz": 1.0, "sizes": [1, 2, 3]}, "config.sizes: expected 2 values"),
        ({"rate_hz": -1.0}, "rate_hz must be > 0"),
        ({}, "missing required key 'rate_hz'"),
        ({"rate_hz": True}, "config.rate_hz: expected a number, got True"),
        ({"rate_hz": 1.0, "sizes": "240x320"}, "config.sizes: expected an array, got str"),
        ({"rate_hz": 1.0, "sizes": [1, 2.5]}, r"config.sizes\[1\]: expected an integer, got 2.5"),
        ({"rate_hz": 1.0, "inner": 3}, "config.inner: expected a table, got int"),
        ({"rate_hz": 1.0, "inner": {"gain": -2.0}}, "config.inner: gain must be >= 0, got -2.0"),
        (
            {"rate_hz": 1.0, "inner": {"mode": "medium"}},
            r"config.inner.mode: 'medium' is not one of \['fast', 'slow'\]",
        ),
        (
            {"rate_hz": 1.0, "inner": {"counts": [1, "2"]}},
            r"config.inner.counts\[1\]: expected an integer, got '2'",
        ),
        ({"rate_hz": 1.0, "label": 5}, "config.label: expected a string, got 5"),
    ],
)
def test_bad_values_name_the_field(data, needle):
    with pytest.raises(ConfigError, match=needle):
        from_mapping(Outer, data)


def test_errors_from_a_file_name_file_table_and_field_on_one_line(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text('rate_hz = 25.0\n[inner]\ngain = "high"\n')
    with pytest.raises(ConfigError) as info:
        from_mapping(Outer, load_toml(path), str(path))
    assert str(info.value) == f"{path}.inner.gain: expected a number, got 'high'"
    assert "\n" not in str(info.value)


def test_bad_toml_is_one_line_error(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("rate_hz = = 3")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_toml(path)
    with pytest.raises(ConfigError, match="no such file"):
        load_toml(tmp_path / "missing.toml")


def test_atomic_write_gives_the_usual_file_mode(tmp_path):
    import os

    umask = os.umask(0o022)
    try:
        path = tmp_path / "x.txt"
        atomic_write_text(path, "hello")
        assert path.read_text() == "hello"
        assert (path.stat().st_mode & 0o777) == 0o644
        assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    finally:
        os.umask(umask)


def test_str_enums_become_members_and_refuse_other_values() -> None:
    """A StrEnum is a str to Python: it must still come back as the enum member."""
    from letac.types import SurfaceKind, SurfaceSpec

    spec = from_mapping(SurfaceSpec, {"kind": "sphere", "radius_mm": 10}, "objects.toml")
    assert spec.kind is SurfaceKind.SPHERE and isinstance(spec.radius_mm, float)
    with pytest.raises(ConfigError, match=r"objects.toml.kind: 'cube' is not one of \['sphere'"):
        from_mapping(SurfaceSpec, {"kind": "cube"}, "objects.toml")
