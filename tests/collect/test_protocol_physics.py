"""The release-until-slip protocol against the rig's physics: labels are where slip began."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from letac.collect.config import CollectionConfig, ProtocolConfig, ProtocolOverride
from letac.collect.protocol import draw_leader_offsets_mm, force_before_slip, run_release_trial
from letac.collect.runner import TrialSpec, randomised_block, sensor_config, simulate_trial
from letac.collect.sim_rig import DualArmSimRig, FollowerArm
from letac.errors import ConfigError
from letac.physics.objects import TRAINING_BLOCKS, load_catalogue
from letac.tactile.render import GelSightRenderer

SMALL = CollectionConfig(trials_per_object=1, frame_height_px=60, frame_width_px=80, store_truth=False)
FRAME_STEP_MM = 4.5 / 60.0  # gripper travel between two frames


@pytest.fixture(scope="module")
def renderer() -> GelSightRenderer:
    return GelSightRenderer(sensor_config(SMALL, 0))


@pytest.mark.parametrize("name", TRAINING_BLOCKS)
def test_label_is_width_at_physical_slip_onset(name: str, renderer: GelSightRenderer) -> None:
    obj = load_catalogue()[name]
    protocol = ProtocolConfig()
    for seed in range(3):
        rng = np.random.default_rng(seed)
        rig = DualArmSimRig(obj, renderer, rng=np.random.default_rng(100 + seed), with_truth=False)
        rec = run_release_trial(rig, protocol, rng)
        assert rec.slipped, rec.end_reason
        assert rec.p_slip_mm == rec.width_mm[rec.slip_index]
        # First frame taken at or after the physical stick-to-slip instant.
        times = np.asarray(rec.time_s) + rec.opening_start_time_s
        first_after = int(np.searchsorted(times, rig.slip_onset_time_s - 1e-9))
        assert rec.slip_index - first_after in (0, 1)
        assert abs(rec.p_slip_mm - rig.slip_onset_width_mm) <= 2 * FRAME_STEP_MM + 1e-9
        # Recording stops 0.2 s after slip was detected (within one frame).
        assert rec.time_s[-1] - rec.time_s[rec.slip_index] == pytest.approx(0.2, abs=1 / 60 + 1e-9)


def test_offsets_stay_in_the_papers_box() -> None:
    rng = np.random.default_rng(0)
    p = ProtocolConfig()
    d = np.array([draw_leader_offsets_mm(p, rng) for _ in range(2000)])
    assert np.all(np.abs(d[:, 0]) < 35.0) and np.all(np.abs(d[:, 1]) < 21.0)
    assert np.abs(d[:, 0]).max() > 33.0 and np.abs(d[:, 1]).max() > 20.0  # fills the box


@pytest.mark.parametrize("name", TRAINING_BLOCKS)
def test_labels_follow_coulomb(name: str, renderer: GelSightRenderer) -> None:
    """p_slip = W0 - squeeze(T / (mu_g + mu_d)): decreasing in the load, as the paper's Fig. 6."""
    obj = load_catalogue()[name]
    protocol = ProtocolConfig()
    loads, labels = [], []
    for seed in range(6):
        rng = np.random.default_rng(seed)
        rig = DualArmSimRig(
            obj, renderer, arm=FollowerArm(), rng=np.random.default_rng(seed), with_truth=False
        )
        rec = run_release_trial(rig, protocol, rng)
        if not rec.slipped:
            continue
        load = rec.load_n[0]
        # Independent reference: the width where friction capacity equals the load.
        f_slip = load / (obj.mu_gel + obj.mu_dummy)
        w_ref = obj.width_mm - rig.law.squeeze_at(f_slip) - FollowerArm().finger_compliance_mm_per_n * f_slip
        assert rec.p_slip_mm == pytest.approx(w_ref, abs=2 * FRAME_STEP_MM + 0.02)
        loads.append(load)
        labels.append(rec.p_slip_mm)
    assert len(loads) >= 4
    slope = np.polyfit(loads, labels, 1)[0]
    assert slope < 0


def test_simulated_trial_is_pure_and_uses_the_randomisation() -> None:
    spec = TrialSpec("gel_block", 3)
    a = simulate_trial(spec, SMALL)
    b = simulate_trial(spec, SMALL)
    assert a.digest() == b.digest()
    c = simulate_trial(TrialSpec("gel_block", 4), SMALL)
    assert c.digest() != a.digest()
    assert a.frames.shape[1:] == (60, 80, 3)
    assert a.label_kind in ("measured", "no_slip")
    assert np.all(np.abs(a.velocity_mm_s) < 1.0)
    if a.label_kind == "measured":
        assert np.all(a.label_mm == a.p_slip_mm) and a.p_slip_mm in a.width_mm
    e = simulate_trial(TrialSpec("empty", 0), SMALL)
    assert e.label_kind == "empty" and not e.in_contact.any() and e.n_frames == 10
    assert np.all((e.label_mm >= 28.0) & (e.label_mm <= 29.0))
    assert e.velocity_mm_s == pytest.approx((e.label_mm - 30.0) / 3.0)
    assert np.all(e.width_mm == 30.0)
    base = load_catalogue()["gel_block"]
    varied = {randomised_block(base, SMALL, np.random.default_rng(s)).mu_gel for s in range(5)}
    assert len(varied) == 5 and all(0.9 * base.mu_gel <= m <= 1.1 * base.mu_gel for m in varied)
    lights = {sensor_config(SMALL, v).light_gain for v in range(4)}
    assert len(lights) == 4 and all(0.85 <= g <= 1.15 for g in lights)
    assert not math.isnan(a.load_r_mm)


@pytest.mark.parametrize("name", TRAINING_BLOCKS)
def test_world_backend_runs_the_same_protocol(name: str, renderer: GelSightRenderer) -> None:
    """On GraspWorld (no finger compliance) the label is still a recorded width just after onset."""
    from letac.collect.world_rig import WorldCollectionRig

    obj = load_catalogue()[name]
    rng = np.random.default_rng(1)
    rig = WorldCollectionRig(obj, renderer, seed=1)
    rec = run_release_trial(rig, ProtocolConfig(), rng)
    assert rec.slipped
    times = np.asarray(rec.time_s) + rec.opening_start_time_s
    first_after = int(np.searchsorted(times, rig.slip_onset_time_s - 1e-9))
    # The 2 kg follower needs up to ~2 frames to pass 5 mm/s once the bare contact lets go.
    assert 0 <= rec.slip_index - first_after <= 2
    assert rec.p_slip_mm == rec.width_mm[rec.slip_index] >= rig.slip_onset_width_mm


def test_world_backend_collects(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import dataclasses

    from letac.collect.config import RigConfig
    from letac.collect.runner import collect_dataset
    from letac.datasets import open_dataset

    cfg = dataclasses.replace(SMALL, objects=("gel_block",), rig=RigConfig(backend="world"))
    report = collect_dataset(cfg, tmp_path / "w", workers=1)
    assert report.trials_written == 1
    ds = open_dataset(tmp_path / "w")
    assert ds.trial_ids() == ["gel_block-00000"]


def test_force_before_slip_inverts_a_linear_spring() -> None:
    # squeeze = c F: the force a margin m before the slip force T / mu is T / mu + m / c
    c, mu, load = 0.02, 1.6, 8.0
    force = force_before_slip(lambda f: c * f, mu, 0.5, load)
    assert force == pytest.approx(load / mu + 0.5 / c, abs=1e-5)
    assert force_before_slip(lambda f: c * f, mu, 0.0, load) == pytest.approx(load / mu, abs=1e-5)


@pytest.mark.parametrize("name", TRAINING_BLOCKS)
def test_start_margin_and_still_frames_follow_the_protocol(name: str, renderer: GelSightRenderer) -> None:
    """With a start margin the trial starts that far before slip (within the slip detection's
    frame or two), after the still frames at the grasp width."""
    obj = load_catalogue()[name]
    protocol = ProtocolConfig(start_margin_mm=(0.8, 0.8), still_frames=6, max_offset_x_mm=35.0)
    rng = np.random.default_rng(4)
    rig = DualArmSimRig(obj, renderer, rng=np.random.default_rng(5), with_truth=False)
    rec = run_release_trial(rig, protocol, rng)
    assert rec.slipped, rec.end_reason
    widths = np.asarray(rec.width_mm)
    assert np.ptp(widths[:6]) < 1e-6  # still frames
    assert widths[7] > widths[0]  # then it opens
    assert rec.time_s[6] == pytest.approx(0.0, abs=1e-9)  # times count from the opening
    margin = rec.p_slip_mm - widths[0]
    assert margin == pytest.approx(0.8, abs=2 * FRAME_STEP_MM + 0.05)


@pytest.mark.parametrize("backend", ["rig", "world"])
def test_a_start_width_starts_every_trial_there_whatever_the_load(
    backend: str, renderer: GelSightRenderer
) -> None:
    """With ``start_width_mm`` every trial starts at that width (the gripper at rest after the
    grasp), whatever its load; the slip still comes where friction equals the load, so the
    margin before slip follows the load (independent reference: the contact law and the finger
    compliance, as in test_labels_follow_coulomb); it takes precedence over a start margin."""
    from letac.collect.world_rig import WorldCollectionRig

    obj = load_catalogue()["rigid_block"]

    def make(seed: int) -> DualArmSimRig | WorldCollectionRig:
        if backend == "rig":
            return DualArmSimRig(obj, renderer, rng=np.random.default_rng(seed), with_truth=False)
        return WorldCollectionRig(obj, renderer, seed=seed)

    def total_squeeze(rig: DualArmSimRig | WorldCollectionRig, force_n: float) -> float:
        if isinstance(rig, DualArmSimRig):
            return rig.law.squeeze_at(force_n) + rig.arm.finger_compliance_mm_per_n * force_n
        return rig._follower_law().squeeze_at(force_n)

    start = obj.width_mm - total_squeeze(make(0), 8.0)  # the width an 8 N grip stands at
    protocol = ProtocolConfig(
        start_width_mm=start,
        start_margin_mm=(0.3, 0.3),
        still_frames=6,
        max_offset_x_mm=3.2,
        max_offset_y_mm=11.0,
        impedance_stiffness_n_per_mm=0.44,
    )
    loads: list[float] = []
    for seed in range(4):
        rig = make(seed)
        assert rig.grasp_force_for_width(start) == pytest.approx(8.0, rel=1e-3)
        rec = run_release_trial(rig, protocol, np.random.default_rng(seed))
        widths = np.asarray(rec.width_mm)
        assert widths[0] == pytest.approx(start, abs=0.02)
        assert np.ptp(widths[:6]) < 1e-3  # the still frames at the start width
        assert rec.slipped, rec.end_reason
        # the margin is where friction equals the load, less the fixed start (the slip is
        # detected up to three frames after its onset at the opening speed)
        f_slip = rec.load_n[0] / (obj.mu_gel + obj.mu_dummy)
        expected = obj.width_mm - total_squeeze(rig, f_slip) - start
        assert rec.p_slip_mm - widths[0] == pytest.approx(expected, abs=3 * FRAME_STEP_MM + 0.02)
        loads.append(rec.load_n[0])
    assert np.ptp(loads) > 0.5  # trials of different loads, all from the one width
    assert rig.grasp_force_for_width(obj.width_mm + 0.5) == 0.0


def test_a_start_width_outside_the_stroke_is_refused() -> None:
    with pytest.raises(ConfigError, match="start_width_mm"):
        ProtocolConfig(start_width_mm=0.0)
    with pytest.raises(ConfigError, match="start_width_mm"):
        ProtocolOverride(start_width_mm=float("nan"))


@pytest.mark.parametrize("margin_mm", [0.2, 1.6])
def test_recorded_frames_keep_the_first_frames_and_the_true_slip_label(
    margin_mm: float, renderer: GelSightRenderer
) -> None:
    """A protocol that keeps 20 frames records exactly the first 20 of the unlimited trial (same
    seeds), and labels the trial with the same slip width even when the slip comes after them."""
    obj = load_catalogue()["rigid_block"]
    full = ProtocolConfig(start_margin_mm=(margin_mm, margin_mm), still_frames=6)
    short = ProtocolConfig(start_margin_mm=(margin_mm, margin_mm), still_frames=6, recorded_frames=20)
    recs = []
    for protocol in (full, short):
        rig = DualArmSimRig(obj, renderer, rng=np.random.default_rng(7), with_truth=False)
        recs.append(run_release_trial(rig, protocol, np.random.default_rng(3)))
    unlimited, kept = recs
    assert len(unlimited.frames) > 20
    assert len(kept.frames) == 20
    assert kept.width_mm == unlimited.width_mm[:20]
    assert all(np.array_equal(a, b) for a, b in zip(kept.frames, unlimited.frames[:20], strict=True))
    assert kept.slipped and kept.p_slip_mm == unlimited.p_slip_mm
    slip_seen = unlimited.slip_index is not None and unlimited.slip_index < 20
    assert (kept.slip_index == unlimited.slip_index) if slip_seen else (kept.slip_index is None)
    # the large margin slips only after the 20 kept frames (6 still + 14 x 0.075 mm < 1.6 mm)
    assert slip_seen == (margin_mm < 1.0)


def test_per_object_protocol_overrides_only_the_named_object() -> None:
    protocol = ProtocolConfig(
        still_frames=6,
        start_margin_mm=(0.3, 1.35),
        per_object={"gel_block": ProtocolOverride(start_margin_mm=(0.6, 1.9), recorded_frames=20)},
    )
    gel = protocol.for_object("gel_block")
    assert gel.start_margin_mm == (0.6, 1.9) and gel.recorded_frames == 20 and gel.still_frames == 6
    assert protocol.for_object("rigid_block") is protocol


def test_per_object_protocol_must_name_collected_objects() -> None:
    protocol = ProtocolConfig(per_object={"gel_blok": ProtocolOverride(recorded_frames=20)})
    with pytest.raises(ConfigError, match="gel_blok"):
        CollectionConfig(protocol=protocol)


def test_shipped_calibrated_collection_follows_the_authors_protocol() -> None:
    """The shipped calibrated-sensor collection config records as AUTHORS_PROTOCOL / AUTHORS_RIG
    (the one statement of the authors' protocol, also used by `letac sensor calibrate`)."""
    from pathlib import Path

    import letac
    from letac.collect.config import AUTHORS_PROTOCOL, AUTHORS_RIG, load_collection_config

    for name in ("letac-sim-profile-collect.toml", "letac-sim-profile-rand-collect.toml"):
        config = load_collection_config(Path(letac.__file__).parent / "checkpoints" / name)
        assert config.protocol == AUTHORS_PROTOCOL
        assert config.rig == AUTHORS_RIG


@pytest.mark.parametrize("backend", ["dual_arm", "world"])
def test_the_pad_rotation_turns_the_load_in_the_image(backend: str, renderer: GelSightRenderer) -> None:
    """The gel's shear follows the leader's offset turned by the rig's pad rotation: along it at
    0 degrees, against it at 180 (the authors' mounting), across it at 90; the same in both rigs."""
    from letac.collect.world_rig import WorldCollectionRig

    obj = load_catalogue()["rigid_block"]
    directions = {}
    for angle in (0.0, 90.0, 180.0):
        rig: DualArmSimRig | WorldCollectionRig
        if backend == "dual_arm":
            rig = DualArmSimRig(obj, renderer, rng=np.random.default_rng(1), pad_rotation_deg=angle)
        else:
            rig = WorldCollectionRig(obj, renderer, pad_rotation_deg=angle)
        rig.grasp(20.0)
        rig.load_block(20.0, 5.0, 0.3)
        patch = rig.contact_patch() if backend == "dual_arm" else rig.world.contact_patch()
        assert patch is not None
        sx, sy = patch.shear_mm
        directions[angle] = np.array([sx, sy]) / math.hypot(sx, sy)
    along = np.array([20.0, 5.0]) / math.hypot(20.0, 5.0)
    np.testing.assert_allclose(directions[0.0], along, atol=1e-6)
    np.testing.assert_allclose(directions[180.0], -along, atol=1e-6)
    np.testing.assert_allclose(directions[90.0], [-along[1], along[0]], atol=1e-6)


@pytest.mark.parametrize("name", TRAINING_BLOCKS)
def test_a_no_load_trial_starts_as_a_loaded_one_and_never_slips(
    name: str, renderer: GelSightRenderer
) -> None:
    """``no_load_fraction`` 1: the same draws grip the block with the same force as the loaded
    trial (its start margin against the load it would have had), then nothing pulls: no offset,
    no load, no slip, released when the fingers leave the block. 0 draws nothing more, so the
    trial is the default protocol's, frame for frame."""
    obj = load_catalogue()[name]
    base = ProtocolConfig(start_margin_mm=(0.8, 0.8), still_frames=6, recorded_frames=40)
    recs = {}
    for fraction in (None, 0.0, 1.0):
        protocol = base if fraction is None else dataclasses.replace(base, no_load_fraction=fraction)
        rig = DualArmSimRig(obj, renderer, rng=np.random.default_rng(5), with_truth=False)
        recs[fraction] = run_release_trial(rig, protocol, np.random.default_rng(4))
    default, zero, none = recs[None], recs[0.0], recs[1.0]
    assert zero.width_mm == default.width_mm and zero.p_slip_mm == default.p_slip_mm
    assert default.slipped and math.hypot(default.offset_x_mm, default.offset_y_mm) > 0.0
    assert none.grasp_force_n == default.grasp_force_n
    assert none.width_mm[0] == pytest.approx(default.width_mm[0], abs=1e-9)
    assert (none.offset_x_mm, none.offset_y_mm) == (0.0, 0.0)
    assert max(none.load_n) == 0.0
    assert not none.slipped and none.end_reason == "released without slip"


def test_per_object_offset_box_and_no_load_share() -> None:
    """A block's own offset box bounds its draws and fills it; its no-load share is its own."""
    protocol = ProtocolConfig(
        max_offset_x_mm=3.2,
        max_offset_y_mm=11.0,
        per_object={"soft_rubber": ProtocolOverride(max_offset_x_mm=5.1, no_load_fraction=0.3)},
    )
    soft, rigid = protocol.for_object("soft_rubber"), protocol.for_object("rigid_block")
    assert (soft.max_offset_x_mm, soft.max_offset_y_mm, soft.no_load_fraction) == (5.1, 11.0, 0.3)
    assert rigid.no_load_fraction == 0.0
    rng = np.random.default_rng(1)
    d = np.array([draw_leader_offsets_mm(soft, rng) for _ in range(2000)])
    assert np.all(np.abs(d[:, 0]) < 5.1) and np.abs(d[:, 0]).max() > 4.9
    assert np.all(np.abs(d[:, 1]) < 11.0)
    with pytest.raises(ConfigError, match="no_load_fraction"):
        ProtocolOverride(no_load_fraction=1.5)
    with pytest.raises(ConfigError, match="max_offset_x_mm"):
        ProtocolOverride(max_offset_x_mm=-1.0)


def test_stratified_draws_hold_the_share_and_cover_the_box() -> None:
    """``stratified``: the no-load trials are within two trials of their share in every run of
    trials from the start (the base-5 van der Corput coordinate below it), and the offsets fill
    the open box evenly (Halton, bases 2 and 3), the loaded trials' too, where independent draws
    of 60 trials are off by one binomial standard deviation (3.5 trials)."""
    from letac.collect.protocol import radical_inverse, stratified_draws

    assert [radical_inverse(k, 2) for k in (1, 2, 3, 4)] == [0.5, 0.25, 0.75, 0.125]
    assert radical_inverse(5, 3) == pytest.approx(2 / 3 + 1 / 9)
    protocol = ProtocolConfig(
        max_offset_x_mm=3.2, max_offset_y_mm=11.0, no_load_fraction=0.3, stratified=True
    )
    draws = [stratified_draws(protocol, i) for i in range(60)]
    for n in (10, 20, 40, 60):
        share = sum(no_load for _, no_load in draws[:n]) / n
        assert abs(share - 0.3) <= 2.0 / n + 1e-9, n
    d = np.array([offsets for offsets, _ in draws])
    assert np.all(np.abs(d[:, 0]) < 3.2) and np.all(np.abs(d[:, 1]) < 11.0)
    # every tenth of the box along each axis holds 6 +- 1 of the 60 trials
    for axis, half in ((0, 3.2), (1, 11.0)):
        counts = np.histogram(d[:, axis], bins=10, range=(-half, half))[0]
        assert counts.min() >= 5 and counts.max() <= 7, counts
    loaded = np.array([offsets for offsets, no_load in draws if not no_load])
    assert np.histogram(loaded[:, 1], bins=4, range=(-11.0, 11.0))[0].min() >= 8  # of 40


def test_the_block_rolls_along_the_load_by_its_compliance(renderer: GelSightRenderer) -> None:
    """``rolling_compliance_mm_per_n``: the contact point moves from the placed centre by k T per
    axis along the load's direction in the pad image (turned by the pad rotation), T the
    impedance load; without a load, or with no compliance, it stays put."""
    obj = load_catalogue()["rigid_block"]
    k = (1.5, 0.5)
    rig = DualArmSimRig(
        obj, renderer, rng=np.random.default_rng(1), contact_centre_mm=(0.3, -0.2),
        pad_rotation_deg=180.0, rolling_compliance_mm_per_n=k,
    )  # fmt: skip
    rig.grasp(20.0)
    assert rig.contact_centre_now_mm() == (0.3, -0.2)
    rig.load_block(3.0, 4.0, 0.3)
    load = rig.tangential_load_n
    assert load == pytest.approx(rig.arm.stiffness_n_per_mm * 5.0, rel=1e-9)
    ux, uy = -3.0 / 5.0, -4.0 / 5.0  # the offset's direction turned by a half turn
    expected = (0.3 + k[0] * load * ux, -0.2 + k[1] * load * uy)
    assert rig.contact_centre_now_mm() == pytest.approx(expected)
    patch = rig.contact_patch()
    assert patch is not None and patch.center_mm == pytest.approx(expected)
    still = DualArmSimRig(obj, renderer, rng=np.random.default_rng(1), contact_centre_mm=(0.3, -0.2))
    still.grasp(20.0)
    still.load_block(3.0, 4.0, 0.3)
    assert still.contact_centre_now_mm() == (0.3, -0.2)


def test_the_rigs_per_block_placement_and_its_bounds() -> None:
    """A block's own centre range and rolling compliance replace the rig's for that block only;
    a rolling compliance out of bounds, on the world backend, or a table naming a block not
    collected is refused naming the fix."""
    from letac.collect.config import RigConfig, RigOverride

    rig = RigConfig(
        contact_centre_x_mm=(-1.0, 1.0), rolling_compliance_mm_per_n=(0.5, 0.2),
        per_object={
            "gel_block": RigOverride(contact_centre_y_mm=(0.1, 0.3), rolling_compliance_mm_per_n=(0.7, 0.1))
        },
    )  # fmt: skip
    gel, rigid = rig.for_object("gel_block"), rig.for_object("rigid_block")
    assert (gel.contact_centre_x_mm, gel.contact_centre_y_mm) == ((-1.0, 1.0), (0.1, 0.3))
    assert (rigid.contact_centre_x_mm, rigid.contact_centre_y_mm) == ((-1.0, 1.0), rig.contact_centre_y_mm)
    assert gel.rolling_compliance_mm_per_n == (0.7, 0.1) and rigid.rolling_compliance_mm_per_n == (0.5, 0.2)
    with pytest.raises(ConfigError, match="rolling_compliance_mm_per_n"):
        RigConfig(rolling_compliance_mm_per_n=(-0.1, 0.0))
    with pytest.raises(ConfigError, match="dual_arm backend only"):
        RigConfig(
            backend="world", per_object={"gel_block": RigOverride(rolling_compliance_mm_per_n=(0.1, 0.0))}
        )
    with pytest.raises(ConfigError, match=r"rig\.per_object names gel_blok"):
        CollectionConfig(rig=RigConfig(per_object={"gel_blok": RigOverride()}))


def test_opened_past_the_block_the_rig_gives_a_near_patch(renderer: GelSightRenderer) -> None:
    """Once the follower opens past the block it no longer touches it (no force, not in contact)
    but the block stays between the fingers, half the opening past its width from the gel: a
    near patch (no dent, approach minus that gap) until the gap exceeds NEAR_GAP_MAX_MM."""
    from letac.types import NEAR_GAP_MAX_MM, WidthCommand

    obj = load_catalogue()["rigid_block"]
    rig = DualArmSimRig(obj, renderer, rng=np.random.default_rng(3), with_truth=False)
    rig.grasp(2.0)
    touching = rig.contact_patch()
    assert touching is not None and touching.gel_depth_mm > 0.0 and touching.squeeze_mm > 0.0
    for target in (obj.width_mm + 0.6, obj.width_mm + 2.0 * NEAR_GAP_MAX_MM + 1.0):
        rig.gripper.command(WidthCommand(target, 40.0))
        rig.advance_to(rig.time_s + 1.0)
        width = rig.gripper.read_state().width_mm
        assert width > obj.width_mm and not rig.in_contact() and rig.grip_force_n == 0.0
        patch = rig.contact_patch()
        if target < obj.width_mm + 2.0 * NEAR_GAP_MAX_MM:
            assert patch is not None and patch.gel_depth_mm == 0.0 and patch.normal_force_n == 0.0
            assert patch.squeeze_mm == pytest.approx(-0.5 * (width - obj.width_mm), abs=1e-9)
            assert renderer.near(patch) and not renderer.dents(patch)
        else:
            assert patch is None
