"""Procedural training objects: seeded, valid, inside their ranges, round-trip through TOML."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest
import tomli_w

from letac.errors import ConfigError
from letac.physics.contact import ContactLaw
from letac.physics.objects import DAILY_OBJECTS, load_catalogue, objects_from_mapping
from letac.physics.procedural import ProceduralRanges, objects_to_mapping, procedural_objects
from letac.types import SurfaceKind


def test_same_seed_same_objects_other_seed_other_objects() -> None:
    a, b, c = procedural_objects(20, seed=3), procedural_objects(20, seed=3), procedural_objects(20, seed=4)
    assert a == b
    assert a != c
    assert list(a) == [f"proc_{i:03d}" for i in range(20)]


def test_objects_stay_inside_their_ranges_and_cover_every_kind() -> None:
    r = ProceduralRanges()
    objects = procedural_objects(200, seed=0)
    kinds = {o.surface.kind for o in objects.values()}
    assert kinds == {
        SurfaceKind.SPHERE,
        SurfaceKind.ELLIPSOID,
        SurfaceKind.CYLINDER,
        SurfaceKind.BOX,
        SurfaceKind.FLAT,
    }
    moduli = [o.elastic_modulus_mpa for o in objects.values()]
    lo, hi = r.elastic_modulus_mpa
    assert all(lo * 0.999 <= e <= hi * 1.001 for e in moduli)
    # log-uniform: about half the objects on either side of the geometric mean
    below = sum(e < math.sqrt(lo * hi) for e in moduli) / len(moduli)
    assert 0.35 < below < 0.65
    smooth = sum(o.surface.texture_amplitude_mm == 0.0 for o in objects.values()) / len(objects)
    assert abs(smooth - r.smooth_fraction) < 0.12
    for o in objects.values():
        assert 0 < o.width_mm <= 110.0
        assert r.mu_gel[0] - 1e-3 <= o.mu_gel <= r.mu_gel[1] + 1e-3
        assert o.mu_dummy <= o.mu_gel
        assert o.damage_force_n is None and o.damage_deformation_mm is None  # collection never breaks them
        # every object can be grasped: the contact law is finite and monotone at collection forces
        law = ContactLaw(o)
        squeeze = [law.squeeze_at(f) for f in (1.0, 5.0, 12.0, 20.0)]
        assert all(math.isfinite(s) for s in squeeze) and squeeze == sorted(squeeze)
        assert squeeze[-1] < o.width_mm  # gel + object approach: never through the object


def test_round_trip_through_the_objects_toml_schema(tmp_path: Path) -> None:
    objects = procedural_objects(12, seed=1)
    path = tmp_path / "objects.toml"
    path.write_text(tomli_w.dumps(objects_to_mapping(objects)))
    assert objects_from_mapping(tomllib.loads(path.read_text()), str(path)) == objects
    # catalogue objects round-trip too (curves, contents, damage limits, sources)
    cat = load_catalogue()
    assert objects_from_mapping(objects_to_mapping(cat), "catalogue") == cat


def test_procedural_names_never_collide_with_the_evaluation_objects() -> None:
    assert not set(procedural_objects(60, seed=0)) & (set(DAILY_OBJECTS) | set(load_catalogue()))


def test_bad_ranges_and_counts_are_errors() -> None:
    with pytest.raises(ConfigError, match="elastic_modulus_mpa"):
        ProceduralRanges(elastic_modulus_mpa=(10.0, 1.0))
    with pytest.raises(ConfigError, match="count"):
        procedural_objects(0)
    with pytest.raises(ConfigError, match="prefix"):
        procedural_objects(3, prefix="bad name")
