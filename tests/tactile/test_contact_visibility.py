"""Whether a frame shows any contact: noise alone never does, a rigid press always does, and a
flat face larger than the pad (uniform indentation, no slope anywhere in view) does not."""

from __future__ import annotations

import numpy as np
import pytest

from letac.errors import InputError
from letac.physics.objects import load_catalogue
from letac.sim.world import GraspWorld, TrialSetup
from letac.tactile.contact import VISIBLE_CONTACT_DN, VISIBLE_CONTACT_FRACTION, contact_visible_fraction
from letac.tactile.render import GelSightRenderer, RenderConfig

THRESHOLD_DN = VISIBLE_CONTACT_DN


def _frame_at_force(renderer: GelSightRenderer, name: str, force_n: float) -> np.ndarray:
    obj = load_catalogue()[name]
    probe = GraspWorld(obj, None, setup=TrialSetup(), hand_over=False, gravity_m_s2=0.0)
    width = obj.width_mm - probe.law.squeeze_at(force_n)
    world = GraspWorld(
        obj,
        None,
        setup=TrialSetup(),
        hand_over=False,
        gravity_m_s2=0.0,
        initial_width_mm=width,
        renderer=renderer,
    )
    return world.sensor.read_frame().image


@pytest.mark.parametrize("noise_std", [1.0, 3.0])
def test_sensor_noise_alone_is_not_contact(noise_std: float) -> None:
    renderer = GelSightRenderer(RenderConfig(noise_std=noise_std))
    reference = renderer.reference_frame().image
    fractions = [
        contact_visible_fraction(renderer.render(None, seq=s).image, reference, THRESHOLD_DN)
        for s in range(1, 17)
    ]
    assert max(fractions) < VISIBLE_CONTACT_FRACTION


def test_rigid_presses_show_and_grow_with_force() -> None:
    renderer = GelSightRenderer()
    reference = renderer.reference_frame().image
    for name in ("egg", "rigid_block", "mushroom"):
        low, high = (
            contact_visible_fraction(_frame_at_force(renderer, name, f), reference, THRESHOLD_DN)
            for f in (4.0, 15.0)
        )
        assert low > 0.01, name
        assert high > low, name


def test_a_flat_face_larger_than_the_pad_is_invisible() -> None:
    # the box of beads' 50 x 40 mm face covers the 18.6 x 14.3 mm pad: the gel is pushed in
    # uniformly, no slope anywhere in view, so the shading does not change
    renderer = GelSightRenderer()
    reference = renderer.reference_frame().image
    assert (
        contact_visible_fraction(_frame_at_force(renderer, "box_of_beads", 10.0), reference, THRESHOLD_DN)
        < VISIBLE_CONTACT_FRACTION
    )


def test_bad_shapes_are_refused() -> None:
    a = np.zeros((24, 32, 3), np.uint8)
    with pytest.raises(InputError, match="same"):
        contact_visible_fraction(a, np.zeros((24, 30, 3), np.uint8), THRESHOLD_DN)
