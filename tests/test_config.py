"""TOML -> dataclass validation: unknown keys, wrong types and range checks name the field."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from letac.config import atomic_write_text, dump_toml, from_mapping, load_toml, require, to_mapping
from letac.errors import ConfigError


@dataclass(frozen=True)
class Inner:
    gain: float = 1.0
    name: str = "x"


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
    ],
)
def test_bad_values_name_the_field(data, needle):
    with pytest.raises(ConfigError, match=needle):
        from_mapping(Outer, data)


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
