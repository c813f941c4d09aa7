"""Fit where the simulated rig places each block on the pad, and how it rolls under the load,
to a real rig's recordings (``letac sensor fit-rig``).

The authors' imprints sit at a fixed place per block, and travel with the leader's offset
(``letac sensor compare``'s placement figures: the footprint, the trials' mean contact signal
whatever its colour, and the first contact frame's imprint centroid against the offsets, a line
per image axis, ``imprint_travel_{x,y}_px_per_mm``). Two rig parameters set them in the
simulation (:class:`letac.collect.config.RigConfig`): each block's contact centre
(``per_object[...].contact_centre_{x,y}_mm``, a range around the place) and the rolling
compliance per block (``per_object[...].rolling_compliance_mm_per_n``: the contact point moves
by it times the external load along the load's direction in the pad image). Each round collects
the blocks with the rig so far, measures both sides alike and moves, per block and axis,

    c <- c + s p,      k <- k + (travel_real - travel_sim) p / (K R_aa),

s the shift (px) that lays the simulated footprint on the real one
(:func:`letac.sensor.compare.footprint_shift`; where the footprints do not pin an axis down,
rest_real - rest_sim, the imprint centroids' lines at no load: under a soft block that centroid
follows one bright edge of a faint imprint, and placed by it the simulated gel block sat 1-2 mm
from the authors'), p the pixel pitch along that axis (mm/px), K the impedance stiffness (N/mm:
under the still frames' full load T = K |d|, the offset d moves the contact point by k K R d),
R_aa the diagonal entry of the pad's turn from the offsets' axes to the image's for that axis
(an axis the turn swaps with the other, |R_aa| < 0.2, keeps its compliance). Both are linear in
what they move, so the rounds converge in two or three. Only real frames are fitted: the
blocks, the sensor profile and the protocol stay as given.

Symbol table (symbol -> code name -> unit):

=============  ===============================  ==========================================
symbol         code name                        unit
=============  ===============================  ==========================================
c              ``contact_centre_{x,y}_mm``      mm, the block's contact centre (range mid)
s              ``FootprintShift.d{x,y}_px``     px, the simulated footprint onto the real one
k              ``rolling_compliance_mm_per_n``  mm/N, per pad axis
rest           ``imprint_rest_{x,y}_px``        px from the frame centre, without a load
travel         ``imprint_travel_{x,y}_px_per_mm``  px per mm of leader offset
p              ``pitch_mm``                     mm/px, per image axis (x, y)
K              ``impedance_stiffness_n_per_mm`` N/mm
R              (``PadTurn`` of ``pad_rotation_deg``)  -, offsets' axes to the image's
=============  ===============================  ==========================================
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from letac.collect.config import MAX_ROLLING_MM_PER_N, CollectionConfig, RigOverride
from letac.collect.runner import collect_dataset
from letac.collect.sim_rig import PadTurn
from letac.config import require
from letac.errors import DataError
from letac.sensor.compare import (
    CompareOptions,
    SideMeasurement,
    canonical_material,
    footprint_shift,
    measure_recording,
)
from letac.sensor.recording import open_recording
from letac.tactile.render.profile import shared_profile

__all__ = ["fit_rig", "placement_update"]

Say = Callable[[str], None]
#: Below this |R_aa| an axis's travel says little about its own compliance (the turn maps the
#: offset mostly onto the other axis); the compliance is kept.
_MIN_TURN_COSINE = 0.2


def _turn_diagonal(pad_rotation_deg: float) -> tuple[float, float]:
    """(R_xx, R_yy) of the pad's turn (:class:`letac.collect.sim_rig.PadTurn`)."""
    turn = PadTurn(pad_rotation_deg)
    return turn.apply(1.0, 0.0)[0], turn.apply(0.0, 1.0)[1]


def placement_update(
    config: CollectionConfig,
    real: SideMeasurement,
    sim: SideMeasurement,
    pitch_mm: tuple[float, float],
) -> tuple[CollectionConfig, dict[str, Any]]:
    """One round of the fit (module docstring): ``config`` with each collected block's contact
    centre and rolling compliance moved by the real minus the simulated placement figures, and
    the round's record (per block: the figures of both sides and the values set). A block
    either side lacks keeps its values. ``pitch_mm`` is the image's pixel pitch (x, y), mm/px.
    The contact centre moves by the footprints' shift along an axis where they give one, else by
    the imprint centroids' rest difference."""
    require(
        len(pitch_mm) == 2 and all(p > 0.0 for p in pitch_mm),
        f"pitch_mm must be two pitches (x, y) > 0, got {pitch_mm}",
    )
    rig = config.rig
    stiffness = config.protocol.impedance_stiffness_n_per_mm
    turn = _turn_diagonal(rig.pad_rotation_deg)
    per_object = dict(rig.per_object)
    record: dict[str, Any] = {}
    for obj in config.objects:
        material = canonical_material(obj)
        fr, fs = real.materials.get(material), sim.materials.get(material)
        if fr is None or fs is None:
            continue
        rests = ((fr.imprint_rest_x_px, fs.imprint_rest_x_px), (fr.imprint_rest_y_px, fs.imprint_rest_y_px))
        travels = (
            (fr.imprint_travel_x_px_per_mm, fs.imprint_travel_x_px_per_mm),
            (fr.imprint_travel_y_px_per_mm, fs.imprint_travel_y_px_per_mm),
        )
        matched = footprint_shift(real, sim, material)
        placed = rig.for_object(obj)
        ranges = (placed.contact_centre_x_mm, placed.contact_centre_y_mm)
        rolling = list(placed.rolling_compliance_mm_per_n)
        centre: list[tuple[float, float]] = []
        for axis in (0, 1):
            lo, hi = ranges[axis]
            a, b = rests[axis]
            along = (matched.dx_px, matched.dy_px)[axis]
            if math.isfinite(along):
                shift = along * pitch_mm[axis]
            elif math.isfinite(a) and math.isfinite(b):
                shift = (a - b) * pitch_mm[axis]
            else:
                shift = 0.0
            centre.append((lo + shift, hi + shift))
            t_real, t_sim = travels[axis]
            if (
                math.isfinite(t_real)
                and math.isfinite(t_sim)
                and abs(turn[axis]) >= _MIN_TURN_COSINE
                and stiffness > 0
            ):
                moved = rolling[axis] + (t_real - t_sim) * pitch_mm[axis] / (stiffness * turn[axis])
                rolling[axis] = min(max(moved, 0.0), MAX_ROLLING_MM_PER_N)
        per_object[obj] = RigOverride(
            contact_centre_x_mm=centre[0],
            contact_centre_y_mm=centre[1],
            rolling_compliance_mm_per_n=(rolling[0], rolling[1]),
        )
        record[obj] = {
            "real_rest_px": [rests[0][0], rests[1][0]],
            "sim_rest_px": [rests[0][1], rests[1][1]],
            "footprint_shift_px": [matched.dx_px, matched.dy_px],
            "footprint_match": matched.match,
            "real_travel_px_per_mm": [travels[0][0], travels[1][0]],
            "sim_travel_px_per_mm": [travels[0][1], travels[1][1]],
            "contact_centre_mm": [list(centre[0]), list(centre[1])],
            "rolling_compliance_mm_per_n": rolling,
        }
    fitted = dataclasses.replace(config, rig=dataclasses.replace(rig, per_object=per_object))
    return fitted, record


def fit_rig(
    data_dir: str | Path,
    config: CollectionConfig,
    *,
    iterations: int = 3,
    trials_per_object: int = 24,
    measure_trials_per_material: int = 24,
    workers: int = 0,
    progress: Say | None = None,
) -> tuple[CollectionConfig, list[dict[str, Any]]]:
    """Fit ``config``'s rig placement to the recordings in ``data_dir`` (module docstring):
    ``iterations`` rounds of ``trials_per_object`` simulated trials per block; the fitted config
    (its trial count and everything but the rig's per-block placement as given) and the rounds'
    records."""
    require(1 <= iterations <= 10, "iterations must be in [1, 10]")
    require(trials_per_object >= 4, "trials_per_object must be >= 4 (a line per axis needs them)")
    require(config.sensor_profile is not None, "fit the rig of a collection that renders on a sensor profile")
    require(
        config.rig.backend == "dual_arm", "the rolling compliance is modelled by the dual_arm backend only"
    )
    say = progress or (lambda _msg: None)
    opts = CompareOptions(max_trials_per_material=measure_trials_per_material)
    say("measuring the real placement")
    real = measure_recording(open_recording(data_dir), opts)
    if not any(canonical_material(o) in real.materials for o in config.objects):
        raise DataError(f"{data_dir} holds none of the collected blocks ({', '.join(config.objects)})")
    profile, _ = shared_profile(config.sensor_profile)
    pitch = (profile.mm_per_px, profile.mm_per_px_y)
    history: list[dict[str, Any]] = []
    current = config
    with tempfile.TemporaryDirectory(prefix="letac-fit-rig-") as tmp:
        for k in range(iterations):
            say(f"round {k + 1} of {iterations}: simulating the blocks")
            trial_config = dataclasses.replace(current, trials_per_object=trials_per_object)
            store = Path(tmp) / f"round{k}.zarr"
            collect_dataset(trial_config, store, workers=workers, force=True)
            sim = measure_recording(open_recording(store), opts)
            current, record = placement_update(current, real, sim, pitch)
            history.append(record)
            for obj, r in record.items():
                rest_r, rest_s = r["real_rest_px"], r["sim_rest_px"]
                travel_r, travel_s = r["real_travel_px_per_mm"], r["sim_travel_px_per_mm"]
                moved = r["footprint_shift_px"]
                say(
                    f"round {k + 1}: {obj} footprint shift {moved[0]:+.1f}, {moved[1]:+.1f} px (match "
                    f"{r['footprint_match']:.2f}); rest real {rest_r[0]:+.1f}, {rest_r[1]:+.1f} px / sim "
                    f"{rest_s[0]:+.1f}, {rest_s[1]:+.1f}; travel real {travel_r[0]:+.1f}, {travel_r[1]:+.1f} "
                    f"px/mm / sim {travel_s[0]:+.1f}, {travel_s[1]:+.1f}"
                )
    return current, history
