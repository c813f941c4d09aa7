"""Object catalogue and the user objects file: contents, sources, validation errors naming the field."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from letac.errors import ConfigError
from letac.physics.contact import GelSpec, softer_than_gel
from letac.physics.objects import (
    DAILY_OBJECTS,
    TRAINING_BLOCKS,
    ObjectSpec,
    load_catalogue,
    load_objects_toml,
)

_GOOD = """
schema_version = 1
[objects.pear]
width_mm = 60.0
mass_kg = 0.15
elastic_modulus_mpa = 1.5
mu_gel = 0.5
mu_dummy = 0.4
surface = { kind = "sphere", radius_mm = 30.0 }
"""


def test_catalogue_has_the_papers_objects() -> None:
    cat = load_catalogue()
    for name in (*TRAINING_BLOCKS, *DAILY_OBJECTS, "peeled_egg", "screwdriver"):
        assert name in cat
    assert len(DAILY_OBJECTS) == 10 and len(TRAINING_BLOCKS) == 4
    assert cat["rigid_block"].elastic_modulus_mpa == 2400.0
    assert cat["gel_block"].elastic_modulus_mpa == pytest.approx(0.9942)
    assert softer_than_gel(cat["peeled_egg"]) and not softer_than_gel(cat["egg"])
    # the regime depends on the gel too: against a gel stiffer than the egg white, both are softer
    assert softer_than_gel(cat["egg"], GelSpec(modulus_mpa=10 * cat["egg"].elastic_modulus_mpa))
    assert cat["box_of_beads"].contents_mass_kg > 0
    assert cat["onion_ring"].damage_force_n is not None


def test_every_catalogue_value_set_has_a_source_or_says_estimate() -> None:
    text = Path(__file__).resolve().parents[2] / "src/letac/sim/catalogue/objects.toml"
    import tomllib

    data = tomllib.loads(text.read_text())
    for name, table in data["objects"].items():
        sources = table.get("sources", {})
        for key in table:
            if key in ("description", "sources", "surface"):
                continue
            if key.startswith("curve_"):
                assert "curve_force_n" in sources, f"{name}.{key} has no source"
                continue
            assert key in sources, f"{name}.{key} has no source"
        for key, text_ in sources.items():
            assert text_.strip(), f"{name}.sources.{key} is empty"


def test_load_user_objects(tmp_path: Path) -> None:
    p = tmp_path / "objs.toml"
    p.write_text(_GOOD)
    objs = load_objects_toml(p)
    assert objs["pear"].name == "pear" and objs["pear"].surface.radius_mm == 30.0


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (("mu_gel = 0.5", "mu_gel = 0.5\ncolour = 'green'"), "colour"),
        (("elastic_modulus_mpa = 1.5", "elastic_modulus_mpa = -1.5"), "elastic_modulus_mpa"),
        (("width_mm = 60.0", "width_mm = 160.0"), "width_mm"),
        (("mass_kg = 0.15", "mass_kg = 'heavy'"), "mass_kg"),
        (('kind = "sphere"', 'kind = "blob"'), "surface.kind"),
        (("radius_mm = 30.0", "radius_mm = 0.0"), "radius_mm"),
        (("mu_dummy = 0.4\n", ""), "mu_dummy"),
        (("mu_dummy = 0.4", "mu_dummy = 0.4\ndamage_force_n = 0.0"), "damage_force_n"),
        (
            ("mu_dummy = 0.4", "mu_dummy = 0.4\ncurve_deformation_mm = [0.0, 1.0]\ncurve_force_n = [0.0]"),
            "curve",
        ),
        (
            ("radius_mm = 30.0 }", "radius_mm = 30.0 }\n[objects.pear.sources]\nweight = 'x'"),
            "sources.weight",
        ),
    ],
)
def test_validation_errors_name_the_field(tmp_path: Path, edit: tuple[str, str], field: str) -> None:
    p = tmp_path / "bad.toml"
    assert edit[0] in _GOOD
    p.write_text(_GOOD.replace(edit[0], edit[1], 1))
    with pytest.raises(ConfigError) as info:
        load_objects_toml(p)
    msg = str(info.value)
    assert field in msg and "bad.toml" in msg and "pear" in msg


def test_file_level_errors(tmp_path: Path) -> None:
    p = tmp_path / "x.toml"
    p.write_text("[things.a]\nx = 1\n")
    with pytest.raises(ConfigError, match="unknown key 'things'"):
        load_objects_toml(p)
    p.write_text("schema_version = 2\n[objects.a]\n")
    with pytest.raises(ConfigError, match="schema_version"):
        load_objects_toml(p)
    with pytest.raises(ConfigError, match="no such file"):
        load_objects_toml(tmp_path / "missing.toml")


def test_jitter_is_seeded_and_bounded() -> None:
    tomato = load_catalogue()["tomato"]
    a = tomato.jittered(np.random.default_rng(4))
    b = tomato.jittered(np.random.default_rng(4))
    c = tomato.jittered(np.random.default_rng(5))
    assert a == b and a != c
    assert a.width_mm == tomato.width_mm and a.damage_force_n == tomato.damage_force_n
    assert 0.5 < a.elastic_modulus_mpa / tomato.elastic_modulus_mpa < 2.0
    assert dataclasses.replace(tomato, uncertainty=0.0).jittered(
        np.random.default_rng(1)
    ) == dataclasses.replace(tomato, uncertainty=0.0)


def test_objectspec_direct_validation() -> None:
    with pytest.raises(ConfigError, match="poisson_ratio"):
        dataclasses.replace(load_catalogue()["egg"], poisson_ratio=0.5)
    assert isinstance(load_catalogue()["egg"], ObjectSpec)
