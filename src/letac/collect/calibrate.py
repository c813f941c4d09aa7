"""Fit a sensor profile to a real GelSight's recordings (``letac sensor calibrate``).

From one recording folder of the sensor (the authors' layout or a letac store) holding
no-contact trials and contact trials of known materials, the fit takes:

1. **from the no-contact frames alone**: the frame size; the background bank (``recordings``
   no-contact trials, evenly spread, kept as their recorded image bytes); the marker lattice of
   their mean (``letac.sensor.measure.marker_lattice``), which with the gel's marker pitch
   (a fact of the sensor, ``marker_pitch_mm``) gives the pixel pitch along x and y; the temporal
   noise per channel; the JPEG quality of the files (from their quantisation tables);
2. **from the contact frames**: the darkening of the view in contact (to start with, the median
   over materials of the mean brightness change in contact, markers masked);
3. **with the simulator in the loop**: the gains on the physics-driven contact signal. A small
   simulated collection of the same materials on the profile so far is measured like the real
   frames, and the marker-field gain is scaled by the ratio of the real to the simulated median
   marker shift, the shading gain by the square root of the ratio of imprint areas (the area
   above a threshold grows faster than linearly with the gain), both as geometric means over the
   materials, and the darkening per channel by the ratio of the summed brightness changes;
   ``iterations`` rounds. Where both sides hold trials with and without an external load, the
   two marker fields are fitted apart: the marker gain on the loaded trials' shift (the shear,
   mostly) and the gel's bulge (``render_overrides["bulge_gain_mm"]``) on the unloaded trials'
   (the squeeze's own field), scaled by the ratio of the two ratios since the marker gain scales
   both. The simulated rounds record as the authors' rig did (``AUTHORS_PROTOCOL``,
   ``AUTHORS_RIG``);
4. **the pad's dome, layer, thickness and bulge width**: the gain fit runs once per candidate
   dome radius (``dome_candidates_mm``, 0 for a flat pad), per candidate thin-layer law of the
   pad (``gel_layers``: "winkler", "incompressible"; ``letac.physics.contact``), per candidate
   gel thickness (``gel_thickness_candidates_mm``; none: ``GelSpec``'s typical 2.5 mm; a thin
   incompressible layer dents under a soft block by h^3, under a rigid one by h, so the
   thickness sets how faint the gel block's imprint is against the print's) and per candidate
   width of the gel's bulge field (``bulge_sigma_candidates_mm``, the override
   ``bulge_sigma_mm``; none: the renderer's), and the candidate whose final simulated collection
   deviates least from the real frames (the largest of max(r, 1/r) over the materials' marker
   shift, imprint area and imprint centroid offset) is kept. A domed pad prints a flat block as
   a disc that grows with the load, with the flattened dome's shading inside it; the authors'
   frames show exactly that;
5. **the colour response and the pressed coating** (``fit_colour_response``, on a domed pad):
   inside the rigid block's imprint (:data:`RESPONSE_MATERIAL`, its trials without a load) the
   pad is pressed flat against the face, so its slope has changed by (x, y) / R_d against the
   untouched dome at (x, y) mm from the contact point; a colour response J (DN per unit slope,
   per channel along x and y) shows there as the colour slope J p / R_d per px (p the pixel
   pitch). The fit starts from J = A_real R_d / p (A: ``letac sensor compare``'s
   ``shading_{c}_{x,y}_dn_per_px``), which the renderer realises with one light per channel
   (:func:`letac.tactile.render.optics.channel_lights`), and each round moves it by the Newton
   step (A_real - A_sim) R_d / p; the shading gain then stays 1. The pressed coating's colour
   change per mm of dent (``SensorProfile.press_darkening_dn_per_mm``) moves by the real minus
   the simulated contrast of the same imprint (``imprint_contrast_{c}_dn``) over
   :data:`PRESS_SENSITIVITY_MM`. Where the pad is flat or the recording holds no rigid block,
   the synthetic light ring is scaled by the shading gain instead.

Pixels are taken as square by default (``square_pixels``): the marker pitch then sets the pixel
pitch along x, and y takes the same; the authors' imprints of the (round) dome are round in the
frames, so their marker grid is rectangular (1.42 x 1.06 mm) rather than their pixels.

Only real frames are fitted: object and collection parameters stay as catalogued.

Symbol table (symbol -> code name -> unit):

=============  ==========================  ===========================================
symbol         code name                   unit
=============  ==========================  ===========================================
s_real, s_sim  ``shift_real/_sim``         px, median marker shift of a material
A_real, A_sim  ``area_real/_sim``          -, median imprint area fraction
g_m            ``marker_gain``             -, updated g_m <- g_m (prod s_real/s_sim)^(1/n)
g_s            ``shading_gain``            -, updated g_s <- g_s (prod A_real/A_sim)^(1/2n)
rho_l, rho_0   ``shift_ratio``,            -, real/sim shift of the loaded and the unloaded
               ``no_load_ratio``              trials (geometric means over the materials)
beta           ``bulge_gain_mm``           mm, updated beta <- beta rho_0 / rho_l
J              ``colour_response_dn``      DN per unit slope, (3, 2)
A              ``shading_dn_per_px``       DN/px, the imprint's colour slopes, (3, 2)
R_d            ``gel_dome_radius_mm``      mm
p              ``mm_per_px``               mm/px
k_p            ``press_darkening_dn_per_mm``  DN/mm, per channel
=============  ==========================  ===========================================
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from letac.collect.config import AUTHORS_PROTOCOL, AUTHORS_RIG, CollectionConfig
from letac.collect.runner import collect_dataset
from letac.config import require
from letac.datasets import open_dataset
from letac.errors import DataError
from letac.physics.contact import GEL_LAYERS
from letac.physics.objects import TRAINING_BLOCKS
from letac.sensor.compare import CompareOptions, SideMeasurement, deviation, measure_recording
from letac.sensor.measure import marker_lattice, mean_frame, temporal_noise
from letac.sensor.recording import open_recording, sample_evenly
from letac.tactile.render.config import MAX_COLOUR_RESPONSE_DN
from letac.tactile.render.profile import (
    MAX_PRESS_DARKENING_DN_PER_MM,
    BackgroundBank,
    SensorProfile,
    save_profile,
)
from letac.tactile.render.sensor import profile_render_config

__all__ = [
    "RESPONSE_MATERIAL",
    "CalibrationOptions",
    "CalibrationResult",
    "calibrate_profile",
    "initial_colour_response",
    "jpeg_quality_of",
    "updated_gains",
]

#: IJG standard luminance quantisation table (JPEG Annex K.1), which libjpeg scales by quality.
_STD_LUMINANCE = np.array(
    [16, 11, 10, 16, 24, 40, 51, 61, 12, 12, 14, 19, 26, 58, 60, 55, 14, 13, 16, 24, 40, 57, 69, 56,
     14, 17, 22, 29, 51, 87, 80, 62, 18, 22, 37, 56, 68, 109, 103, 77, 24, 35, 55, 64, 81, 104, 113, 92,
     49, 64, 78, 87, 103, 121, 120, 101, 72, 92, 95, 98, 112, 100, 103, 99],
    dtype=np.float64,
)  # fmt: skip

Say = Callable[[str], None]


@dataclass(frozen=True)
class CalibrationOptions:
    """Settings of a calibration (see the module docstring).

    ``recordings``: no-contact trials kept in the bank; ``marker_pitch_mm``: the gel's marker
    pitch (GelSight Mini: about 1.42 mm); ``iterations`` and
    ``sim_trials_per_material``: the simulator loop (0 iterations: gains 1);
    ``measure_trials_per_material``: real and simulated trials measured per material; ``seed``:
    the simulated collections' seed; ``square_pixels``, ``dome_candidates_mm`` (mm, 0: flat),
    ``gel_layers``, ``gel_thickness_candidates_mm`` (mm; empty: the typical pad's) and
    ``bulge_sigma_candidates_mm`` (mm; empty: the renderer's) see the module docstring;
    ``fit_colour_response``: on a domed pad, fit the colour response to slope (step 5 of the
    module docstring) rather than a shading gain on the synthetic light ring.
    """

    recordings: int = 12
    marker_pitch_mm: float = 1.42
    square_pixels: bool = True
    dome_candidates_mm: tuple[float, ...] = (0.0,)
    bulge_sigma_candidates_mm: tuple[float, ...] = ()
    gel_layers: tuple[str, ...] = ("winkler",)
    gel_thickness_candidates_mm: tuple[float, ...] = ()
    iterations: int = 2
    sim_trials_per_material: int = 8
    measure_trials_per_material: int = 12
    seed: int = 0
    workers: int = 0
    fit_colour_response: bool = True

    def __post_init__(self) -> None:
        require(1 <= self.recordings <= 200, "recordings must be in [1, 200]")
        require(0.2 <= self.marker_pitch_mm <= 5.0, "marker_pitch_mm must be in [0.2, 5] mm")
        require(0 <= self.iterations <= 10, "iterations must be in [0, 10]")
        require(self.sim_trials_per_material >= 1, "sim_trials_per_material must be >= 1")
        require(self.measure_trials_per_material >= 1, "measure_trials_per_material must be >= 1")
        require(
            len(self.dome_candidates_mm) >= 1
            and all(r == 0.0 or 1.0 <= r <= 10_000.0 for r in self.dome_candidates_mm),
            "dome_candidates_mm must list at least one radius, each 0 (flat) or in [1, 10000] mm",
        )
        require(
            len(self.gel_layers) >= 1 and all(layer in GEL_LAYERS for layer in self.gel_layers),
            f"gel_layers must list at least one of {', '.join(GEL_LAYERS)}",
        )
        require(
            all(0.2 <= h <= 20.0 for h in self.gel_thickness_candidates_mm),
            "gel_thickness_candidates_mm must each be in [0.2, 20] mm (none: the typical pad's)",
        )
        require(
            all(0.05 <= w <= 10.0 for w in self.bulge_sigma_candidates_mm),
            "bulge_sigma_candidates_mm must each be in [0.05, 10] mm (none: the renderer's)",
        )


@dataclass
class CalibrationResult:
    """The fitted profile and bank, the real side's figures, the history of the gain fit (per
    iteration: gains used, simulated shift and area per material) and, where several pads were
    tried, each candidate's largest deviation by its label (``candidate_scores``)."""

    profile: SensorProfile
    bank: BackgroundBank
    real: SideMeasurement
    history: list[dict[str, Any]]
    candidate_scores: dict[str, float] = dataclasses.field(default_factory=dict)


def jpeg_quality_of(path: str | Path) -> int:
    """The libjpeg quality (1-100) whose scaled standard luminance table is closest to the file's
    first quantisation table; 0 when the file is not a JPEG."""
    from PIL import Image

    with Image.open(path) as img:
        tables = getattr(img, "quantization", None)
        if not tables:
            return 0
        table = np.asarray(tables[0], dtype=np.float64)
    best, best_err = 0, math.inf
    for q in range(1, 101):
        scale = 5000.0 / q if q < 50 else 200.0 - 2.0 * q
        scaled = np.clip(np.floor((_STD_LUMINANCE * scale + 50.0) / 100.0), 1.0, 255.0)
        err = float(np.abs(np.sort(scaled) - np.sort(table)).sum())
        if err < best_err:
            best, best_err = q, err
    return best


def _bank(data_dir: Path, n: int, say: Say) -> tuple[BackgroundBank, int]:
    """The no-contact trials as a bank (recorded bytes where the frames are files) and the
    recordings' JPEG quality."""
    import cv2

    dataset = open_dataset(data_dir)
    rows: dict[str, list[int]] = {}
    for i, rec in enumerate(dataset.records):
        if rec.label_kind == "empty":
            rows.setdefault(rec.trial_id, []).append(i)
    if not rows:
        raise DataError(
            f"{data_dir} has no no-contact trials; record the sensor untouched first (docs/sensor.md)"
        )
    chosen = sample_evenly(sorted(rows), n)
    say(f"background bank: {len(chosen)} no-contact recordings")
    encoded: list[bytes] = []
    group: list[int] = []
    quality = 0
    image_path = getattr(dataset, "image_path", None)
    for g, trial in enumerate(chosen):
        for i in rows[trial]:
            if image_path is not None:
                path = Path(image_path(i))
                encoded.append(path.read_bytes())
                quality = quality or jpeg_quality_of(path)
            else:
                bgr = cv2.cvtColor(dataset.image(i), cv2.COLOR_RGB2BGR)
                ok, data = cv2.imencode(".png", bgr)
                if not ok:
                    raise DataError(f"cannot encode frame {i} of {data_dir}")
                encoded.append(data.tobytes())
            group.append(g)
    return BackgroundBank.from_jpeg(encoded, group), quality


def _geometric_ratio(real: SideMeasurement, sim: SideMeasurement, key: str) -> tuple[float, dict[str, float]]:
    """Geometric mean over shared materials of real/sim figure ``key``, and the per-material
    simulated values."""
    logs: list[float] = []
    sim_values: dict[str, float] = {}
    for name, fig in real.materials.items():
        other = sim.materials.get(name)
        if other is None:
            continue
        r, s = float(getattr(fig, key)), float(getattr(other, key))
        sim_values[name] = s
        if math.isfinite(r) and math.isfinite(s) and r > 0.0 and s > 0.0:
            logs.append(math.log(r / s))
    return (math.exp(sum(logs) / len(logs)) if logs else 1.0), sim_values


def _darkening_update(
    real: SideMeasurement, sim: SideMeasurement, darkening_dn: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Darkening per channel scaled by the ratio of the real to the simulated brightness change
    summed over the shared materials (kept where either sum is not a darkening)."""
    out = list(darkening_dn)
    for c in range(3):
        r = sum(f.brightness_change_dn[c] for n, f in real.materials.items() if n in sim.materials)
        s = sum(sim.materials[n].brightness_change_dn[c] for n in real.materials if n in sim.materials)
        if math.isfinite(r) and math.isfinite(s) and r < 0.0 and s < 0.0 and darkening_dn[c] > 0.0:
            out[c] = float(np.clip(darkening_dn[c] * r / s, 0.0, 255.0))
    return out[0], out[1], out[2]


def _simulated(
    profile: SensorProfile, bank: BackgroundBank, options: CalibrationOptions, workdir: Path, round_index: int
) -> SideMeasurement:
    """Collect and measure the training blocks on ``profile``."""
    path = workdir / f"round{round_index}" / f"{profile.name}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    save_profile(path, profile, bank)
    config = CollectionConfig(
        objects=TRAINING_BLOCKS,
        trials_per_object=options.sim_trials_per_material,
        seed=options.seed,
        sensor_profile=str(path),
        protocol=dataclasses.replace(AUTHORS_PROTOCOL, empty_trial_fraction=0.25),
        rig=AUTHORS_RIG,
    )
    store = workdir / f"round{round_index}" / "sim.zarr"
    collect_dataset(config, store, workers=options.workers, force=True)
    opts = CompareOptions(max_trials_per_material=options.measure_trials_per_material)
    return measure_recording(open_recording(store), opts)


def calibrate_profile(
    data_dir: str | Path,
    name: str,
    options: CalibrationOptions | None = None,
    progress: Say | None = None,
) -> CalibrationResult:
    """Fit a :class:`SensorProfile` to the recordings in ``data_dir`` (module docstring)."""
    opts = options or CalibrationOptions()
    say = progress or (lambda _msg: None)
    src = Path(data_dir)
    bank, quality = _bank(src, opts.recordings, say)
    stacks = [bank.frames[idx] for idx in bank.groups]
    lattice = marker_lattice(mean_frame(stacks))
    noise = temporal_noise([s for s in stacks if s.shape[0] >= 2])
    say("measuring the real contact frames")
    real = measure_recording(
        open_recording(src), CompareOptions(max_trials_per_material=opts.measure_trials_per_material), say
    )
    darkening = np.nanmedian(
        np.array([f.brightness_change_dn for f in real.materials.values()], dtype=np.float64), axis=0
    )
    darkening = np.where(np.isfinite(darkening), -darkening, 0.0)
    h, w = int(bank.frames.shape[1]), int(bank.frames.shape[2])
    measured = {
        "lattice_cols": float(lattice.cols),
        "lattice_rows": float(lattice.rows),
        "lattice_spacing_x_px": float(lattice.spacing_x_px),
        "lattice_spacing_y_px": float(lattice.spacing_y_px),
        "dot_w_px": float(lattice.dot_w_px),
        "dot_h_px": float(lattice.dot_h_px),
        "noise_diff_std_r_dn": float(noise.diff_std_dn[0]),
        "noise_diff_std_g_dn": float(noise.diff_std_dn[1]),
        "noise_diff_std_b_dn": float(noise.diff_std_dn[2]),
    }
    for mat, fig in real.materials.items():
        measured[f"{mat}_marker_shift_px"] = float(fig.marker_shift_px)
        measured[f"{mat}_imprint_area_fraction"] = float(fig.imprint_area_fraction)
    pitch_y_px = lattice.spacing_x_px if opts.square_pixels else lattice.spacing_y_px
    profile = SensorProfile(
        name=name,
        source=str(src.name),
        height_px=h,
        width_px=w,
        mm_per_px=opts.marker_pitch_mm / float(lattice.spacing_x_px),
        mm_per_px_y=opts.marker_pitch_mm / float(pitch_y_px),
        darkening_dn=(float(darkening[0]), float(darkening[1]), float(darkening[2])),
        jpeg_quality=quality,
        measured={k: v for k, v in measured.items() if math.isfinite(v)},
    )
    base = profile
    best: tuple[float, SensorProfile, list[dict[str, Any]]] | None = None
    scores: dict[str, float] = {}
    widths: tuple[float | None, ...] = opts.bulge_sigma_candidates_mm or (None,)
    thicknesses: tuple[float | None, ...] = opts.gel_thickness_candidates_mm or (None,)
    candidates = [
        (r, w, lay, th)
        for lay in opts.gel_layers
        for r in opts.dome_candidates_mm
        for th in thicknesses
        for w in widths
    ]
    with tempfile.TemporaryDirectory(prefix="letac-calibrate-") as tmp:
        for radius, sigma, layer, thickness in candidates:
            dome = radius if radius > 0.0 else None
            label = (
                ("flat" if dome is None else f"R {radius:g} mm")
                + ("" if thickness is None else f", h {thickness:g} mm")
                + ("" if sigma is None else f", bulge {sigma:g} mm")
                + ("" if len(opts.gel_layers) == 1 else f", {layer}")
            )
            say(f"pad {label}")
            overrides = {} if sigma is None else {"bulge_sigma_mm": sigma}
            start = dataclasses.replace(
                base,
                gel_dome_radius_mm=dome,
                gel_layer=layer,
                gel_thickness_mm=thickness,
                render_overrides=overrides,
            )
            response = initial_colour_response(start, real) if opts.fit_colour_response else None
            if response is not None:
                start = dataclasses.replace(
                    start, colour_response_dn=_response_tuple(response), shading_gain=(1.0, 1.0, 1.0)
                )
            workdir = Path(tmp) / f"dome{radius:g}-h{thickness}-bulge{sigma}-{layer}"
            fitted, history = _fit_gains(start, bank, real, opts, workdir, say)
            if len(candidates) == 1:
                return CalibrationResult(profile=fitted, bank=bank, real=real, history=history)
            sim = _simulated(fitted, bank, opts, workdir, opts.iterations)
            scores[label] = _dome_score(real, sim)
            say(f"pad {label}: largest deviation {scores[label]:.2f}")
            if best is None or scores[label] < best[0]:
                best = (scores[label], fitted, history)
    assert best is not None
    return CalibrationResult(profile=best[1], bank=bank, real=real, history=best[2], candidate_scores=scores)


#: The figures a dome candidate is judged by (the shape and strength of the contact signal).
_DOME_FIGURES = ("marker_shift_px", "imprint_area_fraction", "centroid_offset_px")


def _dome_score(real: SideMeasurement, sim: SideMeasurement) -> float:
    """Largest max(r, 1/r) over the shared materials' :data:`_DOME_FIGURES` (inf if none)."""
    worst = 0.0
    for name, fig in real.materials.items():
        other = sim.materials.get(name)
        if other is None:
            continue
        for key in _DOME_FIGURES:
            r, s = float(getattr(fig, key)), float(getattr(other, key))
            if math.isfinite(r) and math.isfinite(s) and r > 0.0 and s > 0.0:
                worst = max(worst, deviation(r, s, 0.0))
    return worst if worst > 0.0 else math.inf


def _fit_gains(
    profile: SensorProfile,
    bank: BackgroundBank,
    real: SideMeasurement,
    opts: CalibrationOptions,
    workdir: Path,
    say: Say,
) -> tuple[SensorProfile, list[dict[str, Any]]]:
    """The simulator-in-the-loop fit of the marker and shading gains, the bulge and the
    darkening (module docstring, step 3), from ``profile``; the fitted profile and the rounds'
    history."""
    history: list[dict[str, Any]] = []
    for k in range(opts.iterations):
        say(f"gain fit, round {k + 1} of {opts.iterations}: simulating the blocks")
        sim = _simulated(profile, bank, opts, workdir, k)
        profile, record = updated_gains(profile, real, sim)
        history.append(record)
        if "colour_response_dn" in record:
            contrast = record["sim_imprint_contrast_dn"]
            shading = (
                "colour response and press darkening "
                + "/".join(f"{v:.1f}" for v in record["press_darkening_dn_per_mm"])
                + " DN/mm give real/sim area "
                + f"{record['area_ratio']:.3f}, rigid contrast "
                + ("-" if contrast is None else "/".join(f"{v:+.1f}" for v in contrast))
                + " DN"
            )
        else:
            shading = (
                f"shading gain {record['shading_gain'][0]:.3f} gives real/sim area {record['area_ratio']:.3f}"
            )
        say(
            f"round {k + 1}: marker gain {record['marker_gain']:.3f} gives real/sim shift "
            f"{record['shift_ratio']:.3f}; {shading}"
            + (
                f"; bulge {record['bulge_gain_mm']:.3f} mm gives real/sim unloaded shift "
                f"{record['no_load_ratio']:.3f}"
                if "no_load_ratio" in record
                else ""
            )
        )
    return profile, history


#: The material whose imprint calibrates the colour response: a flat rigid face on the domed pad
#: flattens the dome, whose slopes are known, and adds none of its own.
RESPONSE_MATERIAL = "rigid"


def _response_per_slope(profile: SensorProfile) -> NDArray[np.float64] | None:
    """(2,) factors from a colour slope across the imprint (DN/px, along x and y) to the colour
    response (DN per unit surface slope): R_d / pitch. Inside a flat face's imprint on a dome of
    radius R_d the surface is pressed flat, so against the untouched dome its slope changes by
    (x, y) / R_d at (x, y) mm from the contact point: a response J shows as the colour slope
    J pitch / R_d per px. None on a flat pad (no known slopes in the imprint)."""
    if profile.gel_dome_radius_mm is None:
        return None
    r = profile.gel_dome_radius_mm
    return np.array([r / profile.mm_per_px, r / profile.mm_per_px_y], dtype=np.float64)


def _response_figure(side: SideMeasurement, name: str, shape: tuple[int, ...]) -> NDArray[np.float64] | None:
    """:data:`RESPONSE_MATERIAL`'s figure ``name`` of ``side`` as an array of ``shape``; None where
    the material or a value of it is missing."""
    fig = side.materials.get(RESPONSE_MATERIAL)
    if fig is None:
        return None
    a = np.asarray(getattr(fig, name), dtype=np.float64).reshape(shape)
    return a if np.all(np.isfinite(a)) else None


def _slopes(side: SideMeasurement) -> NDArray[np.float64] | None:
    """(3, 2) colour slopes of :data:`RESPONSE_MATERIAL`'s imprint, DN/px; None where unmeasured."""
    return _response_figure(side, "shading_dn_per_px", (3, 2))


def initial_colour_response(profile: SensorProfile, real: SideMeasurement) -> NDArray[np.float64] | None:
    """J (3, 2), DN per unit slope, read off the real imprint's colour slopes
    (:func:`_response_per_slope`); None on a flat pad or without a measured rigid block."""
    factor, a_real = _response_per_slope(profile), _slopes(real)
    if factor is None or a_real is None:
        return None
    return a_real * factor[None, :]


def _colour_response_update(
    profile: SensorProfile, real: SideMeasurement, sim: SideMeasurement
) -> NDArray[np.float64] | None:
    """J moved by a Newton step on the real minus the simulated colour slopes (the slope is
    linear in J with the known factor, so one step closes what the rim and the clamp at steep
    slopes leave); None where the profile has no response or a side lacks the slopes."""
    factor, a_real, a_sim = _response_per_slope(profile), _slopes(real), _slopes(sim)
    if profile.colour_response_dn is None or factor is None or a_real is None or a_sim is None:
        return None
    j = np.asarray(profile.colour_response_dn, dtype=np.float64)
    return np.clip(j + (a_real - a_sim) * factor[None, :], -MAX_COLOUR_RESPONSE_DN, MAX_COLOUR_RESPONSE_DN)


#: The rigid block's mean gel dent inside its imprint's disc, mm, as the press darkening's fit
#: assumes it: how far the imprint's contrast moves per DN/mm of press darkening. On the
#: authors' pad the simulated print dents the gel 0.2-0.3 mm (the bulge's lift included) and
#: the contrast moved by 0.2-0.25 mm per DN/mm between rounds; a fixed step converges for any
#: true value below twice it (0.1 mm oscillated) and needs no secant across rounds, whose
#: noise would enter the step.
PRESS_SENSITIVITY_MM = 0.25


def _contrast(side: SideMeasurement) -> NDArray[np.float64] | None:
    """(3,) imprint contrast of :data:`RESPONSE_MATERIAL`, DN; None where unmeasured."""
    return _response_figure(side, "imprint_contrast_dn", (3,))


def _press_update(
    profile: SensorProfile, real: SideMeasurement, sim: SideMeasurement
) -> tuple[float, float, float] | None:
    """The press darkening moved so that the rigid block's simulated imprint contrast meets the
    real one: k_p + (c_real - c_sim) / :data:`PRESS_SENSITIVITY_MM` per channel (the press
    darkening is additive, so the contrast moves by the mean dent times its change). None
    where a side lacks the contrast."""
    c_real, c_sim = _contrast(real), _contrast(sim)
    if c_real is None or c_sim is None:
        return None
    k = np.asarray(profile.press_darkening_dn_per_mm, dtype=np.float64)
    moved = np.clip(
        k + (c_real - c_sim) / PRESS_SENSITIVITY_MM,
        -MAX_PRESS_DARKENING_DN_PER_MM,
        MAX_PRESS_DARKENING_DN_PER_MM,
    )
    return float(moved[0]), float(moved[1]), float(moved[2])


def updated_gains(
    profile: SensorProfile, real: SideMeasurement, sim: SideMeasurement
) -> tuple[SensorProfile, dict[str, Any]]:
    """One round of the gain fit (module docstring, step 3): ``profile`` with its marker and
    shading gains, bulge and darkening moved by the real/sim ratios of ``sim``, measured on it,
    and the round's record (the values used, the simulated figures and the ratios). A profile
    with a colour response has it moved by :func:`_colour_response_update` instead of the
    shading gain (which stays 1: the response carries the strength), and its press darkening by
    :func:`_press_update`."""
    split = _has_load_split(real) and _has_load_split(sim)
    shift_ratio, shifts = _geometric_ratio(
        real, sim, "marker_shift_loaded_px" if split else "marker_shift_px"
    )
    area_ratio, areas = _geometric_ratio(real, sim, "imprint_area_fraction")
    record: dict[str, Any] = {
        "marker_gain": profile.marker_gain,
        "shading_gain": list(profile.shading_gain),
        "darkening_dn": list(profile.darkening_dn),
        "sim_marker_shift_px": shifts,
        "sim_imprint_area_fraction": areas,
        "shift_ratio": shift_ratio,
        "area_ratio": area_ratio,
    }
    overrides = dict(profile.render_overrides)
    if split:
        no_load_ratio, no_load_shifts = _geometric_ratio(real, sim, "marker_shift_no_load_px")
        beta = _bulge_gain_mm(profile)
        record.update(
            bulge_gain_mm=beta, sim_marker_shift_no_load_px=no_load_shifts, no_load_ratio=no_load_ratio
        )
        # the marker gain scales the bulge too: the unloaded field moves by rho_0 in all
        overrides["bulge_gain_mm"] = float(np.clip(beta * no_load_ratio / shift_ratio, 0.0, 10.0))
    response = profile.colour_response_dn
    press = profile.press_darkening_dn_per_mm
    g_s = profile.shading_gain[0]
    if response is None:
        g_s = float(np.clip(g_s * math.sqrt(area_ratio), 0.05, 10.0))
    else:
        record["colour_response_dn"] = [list(row) for row in response]
        a_sim, c_sim = _slopes(sim), _contrast(sim)
        record["sim_colour_slopes_dn_per_px"] = None if a_sim is None else a_sim.tolist()
        record["press_darkening_dn_per_mm"] = list(press)
        record["sim_imprint_contrast_dn"] = None if c_sim is None else c_sim.tolist()
        moved = _colour_response_update(profile, real, sim)
        if moved is not None:
            response = _response_tuple(moved)
        pressed = _press_update(profile, real, sim)
        if pressed is not None:
            press = pressed
    fitted = dataclasses.replace(
        profile,
        marker_gain=float(np.clip(profile.marker_gain * shift_ratio, 0.01, 10.0)),
        shading_gain=(g_s, g_s, g_s),
        colour_response_dn=response,
        press_darkening_dn_per_mm=press,
        darkening_dn=_darkening_update(real, sim, profile.darkening_dn),
        render_overrides=overrides,
    )
    return fitted, record


def _response_tuple(
    j: NDArray[np.float64],
) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """J (3, 2) as the profile's nested tuple."""
    return (
        (float(j[0, 0]), float(j[0, 1])),
        (float(j[1, 0]), float(j[1, 1])),
        (float(j[2, 0]), float(j[2, 1])),
    )


def _has_load_split(side: SideMeasurement) -> bool:
    """True when every material of ``side`` has marker shifts of trials with and without a load."""
    return bool(side.materials) and all(
        math.isfinite(f.marker_shift_no_load_px) and math.isfinite(f.marker_shift_loaded_px)
        for f in side.materials.values()
    )


def _bulge_gain_mm(profile: SensorProfile) -> float:
    """The gel's bulge gain the profile renders with (its override, else the renderer's)."""
    return profile_render_config(profile).bulge_gain_mm
