"""How a LeTac model's predicted travel depends on the grip force, per object (a diagnostic).

When a trained model fails in closed loop on an object, the first question is what it predicts on
that object's frames at each grip force. :func:`model_response` answers it from the simulator:
for every object and force F it places the object at rest between the fingers at the width that
gives F (:meth:`letac.physics.contact.ContactLaw.squeeze_at`), renders the sensor's frame, encodes
it and solves the unconstrained layer problem (:func:`letac.control.mpc_problem.solve_layer`).
The predicted terminal travel p*_{n+N} - p_n says what the controller wants on that frame: < 0
close further, > 0 open. A model that holds an object stably predicts a travel that falls through
zero as F grows, with the zero crossing at a force that holds without damage; a model whose
travel stays negative at every force squeezes that object to the force limit, and one that never
goes negative does not grasp it. The visible fraction of each frame
(:func:`letac.tactile.contact.contact_visible_fraction`) shows whether the camera saw anything:
a response on an invisible frame is the model's reply to an empty picture.
:func:`plot_response` draws the table.

Symbols (paper -> code -> unit):
    F                       ``forces_n``                    N, requested grip force
    p_n                     width at which the frame is taken   mm (object width - squeeze at F)
    v_n                     ``speed_mm_s``                  mm/s, enters the layer only (the frame is static)
    f_n                     the encoder's embedding          1, (M,)
    p*_{n+N} - p_n          ``travel_mm``                   mm, predicted terminal travel (< 0 closes)
    T                       ``load_n``                      N, tangential load on the object (pad x)
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from letac.config import atomic_write_bytes
from letac.control.letac_mpc import RuntimeModelLike
from letac.control.mpc_problem import solve_layer
from letac.errors import InputError
from letac.physics.objects import DAILY_OBJECTS, TRAINING_BLOCKS, ObjectSpec
from letac.sim.world import GraspWorld, TrialSetup
from letac.tactile.contact import VISIBLE_CONTACT_DN, VISIBLE_CONTACT_FRACTION, contact_visible_fraction

if TYPE_CHECKING:
    from letac.tactile.render import GelSightRenderer, RenderConfig, SimulatedGelSight

__all__ = [
    "DEFAULT_FORCES_N",
    "DEFAULT_RESPONSE_OBJECTS",
    "LOAD_SETTLE_S",
    "NO_CONTACT_WIDTH_MM",
    "VISIBLE_MIN_FRACTION",
    "VISIBLE_THRESHOLD_DN",
    "ResponseTable",
    "model_response",
    "plot_response",
]

#: The objects ``letac eval-response`` looks at by default: the four training blocks, the paper's
#: ten daily objects and the screwdriver of the collision experiment.
DEFAULT_RESPONSE_OBJECTS: tuple[str, ...] = (*TRAINING_BLOCKS, *DAILY_OBJECTS, "screwdriver")
#: Default grip forces, N: from a light touch to beyond the paper's open-loop threshold (10 N).
DEFAULT_FORCES_N: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0, 8.0, 15.0)
#: Visibility thresholds (grey levels; fraction of the frame): the tactile module's, which the data
#: collection's defaults use too, so "visible" means the same in both places.
VISIBLE_THRESHOLD_DN = VISIBLE_CONTACT_DN
VISIBLE_MIN_FRACTION = VISIBLE_CONTACT_FRACTION
#: Time the world is stepped at rest before the frame is taken, s: the tangential load (and the
#: gel shear it causes) acts from the first step on; five 1 ms steps change the grip force by the
#: objects' stress relaxation only (well under 1 % for relaxation times of ~1 s).
LOAD_SETTLE_S = 0.005
#: Width of the no-contact reference case, mm (the collection's no-contact width; the predicted
#: travel does not depend on the width, only on the frame and the speed).
NO_CONTACT_WIDTH_MM = 30.0


@dataclass(frozen=True, eq=False)
class ResponseTable:
    """Predicted terminal travel per object (rows) and requested grip force (columns).

    ``travel_mm`` (O, F): p*_{n+N} - p_n in mm (< 0: the controller closes on that frame);
    ``visible_fraction`` (O, F): fraction of the 4x area-reduced frame that differs from the
    sensor's no-contact frame by more than ``visible_threshold_dn`` grey levels; ``width_mm``
    (O, F): the gripper width at which the frame was taken; ``grip_force_n`` (O, F): the world's
    true grip force when it was taken (the requested force minus a little stress relaxation, or
    less where the gripper's force limit or its minimum width stopped it, 0 where the object was
    lost); ``sliding`` (O, F): the tangential load exceeded the friction capacity, so the object
    slid during the settle time (the frame shows gross slip, or no contact where it left the
    fingers: a light object under a load well above mu F slides out within milliseconds). The no-contact
    frame's travel and visible fraction are ``no_contact_travel_mm`` and
    ``no_contact_visible_fraction``. ``source`` names the model (its file, or ``"in-memory"``).
    """

    object_names: tuple[str, ...]
    forces_n: NDArray[np.float64]
    travel_mm: NDArray[np.float64]
    visible_fraction: NDArray[np.float64]
    width_mm: NDArray[np.float64]
    grip_force_n: NDArray[np.float64]
    sliding: NDArray[np.bool_]
    no_contact_travel_mm: float
    no_contact_visible_fraction: float
    speed_mm_s: float
    load_n: float
    seed: int
    source: str
    visible_threshold_dn: float = VISIBLE_THRESHOLD_DN
    visible_min_fraction: float = VISIBLE_MIN_FRACTION

    @property
    def visible(self) -> NDArray[np.bool_]:
        """(O, F): whether the camera showed the contact (fraction above ``visible_min_fraction``)."""
        return np.asarray(self.visible_fraction > self.visible_min_fraction)

    def to_json_dict(self) -> dict[str, Any]:
        """The table as plain JSON types (per-object lists in the order of ``forces_n``)."""

        def per_object(values: NDArray[Any]) -> dict[str, list[Any]]:
            return {name: values[i].tolist() for i, name in enumerate(self.object_names)}

        return {
            "source": self.source,
            "objects": list(self.object_names),
            "forces_n": self.forces_n.tolist(),
            "speed_mm_s": self.speed_mm_s,
            "load_n": self.load_n,
            "seed": self.seed,
            "visible_threshold_dn": self.visible_threshold_dn,
            "visible_min_fraction": self.visible_min_fraction,
            "no_contact_travel_mm": self.no_contact_travel_mm,
            "no_contact_visible_fraction": self.no_contact_visible_fraction,
            "travel_mm": per_object(self.travel_mm),
            "visible_fraction": per_object(self.visible_fraction),
            "visible": per_object(self.visible),
            "width_mm": per_object(self.width_mm),
            "grip_force_n": per_object(self.grip_force_n),
            "sliding": per_object(self.sliding),
        }


def _as_model(model: str | os.PathLike[str] | RuntimeModelLike) -> tuple[RuntimeModelLike, str]:
    if isinstance(model, (str, os.PathLike)):
        from letac.learning.runtime import load_runtime_model

        return load_runtime_model(model), str(model)
    return model, str(getattr(model, "source", "in-memory"))


def _check_inputs(
    objects: Mapping[str, ObjectSpec], forces_n: Sequence[float], speed_mm_s: float, load_n: float
) -> NDArray[np.float64]:
    if not objects:
        raise InputError("model_response needs at least one object; pass a mapping name -> ObjectSpec")
    forces = np.asarray([float(f) for f in forces_n], dtype=np.float64)
    if forces.size == 0 or not np.all(np.isfinite(forces)) or np.any(forces <= 0.0):
        raise InputError(
            f"forces_n must be one or more finite forces > 0 N, got {list(forces_n)}; "
            "the no-contact case is reported separately"
        )
    if not math.isfinite(speed_mm_s):
        raise InputError(f"speed_mm_s must be finite, got {speed_mm_s}")
    if not math.isfinite(load_n):
        raise InputError(f"load_n must be finite, got {load_n}")
    return forces


def model_response(
    checkpoint_or_runtime_model: str | os.PathLike[str] | RuntimeModelLike,
    objects: Mapping[str, ObjectSpec],
    forces_n: Sequence[float],
    *,
    speed_mm_s: float = 0.0,
    load_n: float = 0.0,
    seed: int = 0,
    renderer_config: RenderConfig | None = None,
    sensor: SimulatedGelSight | None = None,
) -> ResponseTable:
    """Predicted terminal travel of a model on every object at every grip force (see the module).

    ``checkpoint_or_runtime_model``: a checkpoint or runtime file (loaded with
    :func:`letac.learning.runtime.load_runtime_model`) or anything with ``encoder``, ``a_f``,
    ``l_f`` and ``layer_config`` (a ``RuntimeModel``, the stand-in). Each frame comes from a
    :class:`~letac.sim.world.GraspWorld` at rest: no gravity, no arm trajectory, no hand-over, the
    contact centred on the pad (``TrialSetup()``), the gripper holding the width that gives the
    force in ``forces_n`` (N, > 0). ``load_n`` (N) is a constant tangential load on the object along
    the pad's x axis (:meth:`GraspWorld.set_external_load`), so the marker field shows its shear;
    the world is stepped :data:`LOAD_SETTLE_S` at rest before every frame, with or without a load,
    so that results with and without a load differ by the load only. ``speed_mm_s`` is v_n of the
    layer problem (the frame itself is static). ``seed`` seeds the world and picks the renderer's
    noise frame (bank index ``seed``). ``sensor``: render on this simulated sensor (e.g. one on
    a real sensor's profile, whose gel pad the world's contact mechanics then use: what a
    closed loop on that profile shows the model) instead of the synthetic renderer of
    ``renderer_config``. Same inputs, same table, bit for bit.
    """
    from letac.tactile.render import GelSightRenderer

    forces = _check_inputs(objects, forces_n, speed_mm_s, load_n)
    model, source = _as_model(checkpoint_or_runtime_model)
    if sensor is not None and renderer_config is not None:
        raise InputError("model_response takes a sensor or a renderer_config, not both")
    renderer: SimulatedGelSight | GelSightRenderer = (
        sensor.with_recording(seed) if sensor is not None else GelSightRenderer(renderer_config)
    )
    reference = renderer.reference_frame().image
    take_reference = getattr(model.encoder, "set_reference", None)
    if callable(take_reference):  # a difference-input model subtracts the sensor's no-contact frame
        take_reference(reference)
    setup = TrialSetup()
    names = tuple(objects)
    shape = (len(names), forces.size)
    widths = np.zeros(shape)
    grip = np.zeros(shape)
    visible = np.zeros(shape)
    sliding = np.zeros(shape, dtype=bool)
    embeddings: list[NDArray[np.float64]] = []
    for i, name in enumerate(names):
        obj = objects[name]
        law = GraspWorld(
            obj, None, renderer=renderer, setup=setup, hand_over=False, gravity_m_s2=0.0, seed=seed
        ).law  # the sensor's pad: the width that gives the force on it
        for j, force_n in enumerate(forces):
            width = obj.width_mm - law.squeeze_at(float(force_n))
            world = GraspWorld(
                obj,
                None,
                renderer=renderer,
                seed=seed,
                initial_width_mm=width,
                setup=setup,
                gravity_m_s2=0.0,
                hand_over=False,
            )
            world.set_external_load(load_n)
            world.advance(LOAD_SETTLE_S)
            status = world.status
            frame = renderer.render(world.contact_patch(), time_s=world.time_s, seq=seed, with_truth=False)
            widths[i, j] = status.width_mm
            grip[i, j] = status.normal_force_n
            sliding[i, j] = status.sliding or status.dropped
            visible[i, j] = contact_visible_fraction(frame.image, reference, VISIBLE_THRESHOLD_DN)
            embeddings.append(np.asarray(model.encoder.encode(frame.image), dtype=np.float64))
    empty = renderer.render(None, seq=seed, with_truth=False).image
    embeddings.append(np.asarray(model.encoder.encode(empty), dtype=np.float64))
    start = np.append(widths.ravel(), NO_CONTACT_WIDTH_MM)
    predicted = solve_layer(model.layer_config, model.a_f, model.l_f, np.stack(embeddings), start, speed_mm_s)
    travel = predicted[:, -1] - start
    return ResponseTable(
        object_names=names,
        forces_n=forces,
        travel_mm=travel[:-1].reshape(shape),
        visible_fraction=visible,
        width_mm=widths,
        grip_force_n=grip,
        sliding=sliding,
        no_contact_travel_mm=float(travel[-1]),
        no_contact_visible_fraction=contact_visible_fraction(empty, reference, VISIBLE_THRESHOLD_DN),
        speed_mm_s=float(speed_mm_s),
        load_n=float(load_n),
        seed=int(seed),
        source=source,
    )


def _panels(table: ResponseTable) -> list[tuple[str, list[int]]]:
    blocks = [i for i, n in enumerate(table.object_names) if n in TRAINING_BLOCKS]
    others = [i for i, n in enumerate(table.object_names) if n not in TRAINING_BLOCKS]
    if blocks and others:
        return [("training blocks", blocks), ("other objects", others)]
    return [("objects", blocks or others)]


def plot_response(table: ResponseTable, path: str | os.PathLike[str], *, title: str = "") -> Path:
    """Draw travel vs grip force per object into a PNG at ``path`` (written atomically).

    One line per object (training blocks and other objects in two panels when both occur), a
    zero line (above it the controller opens, below it closes), the no-contact travel as a dashed
    line; markers are filled where the camera showed the contact and hollow where the frame was
    not visible, crossed where the tangential load made the object slide.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    panels = _panels(table)
    fig, axes = plt.subplots(
        1, len(panels), figsize=(6.2 * len(panels), 5.0), sharey=True, squeeze=False, layout="constrained"
    )
    cmap = plt.get_cmap("tab10")
    styles = ("-", "--", ":", "-.")
    forces = table.forces_n
    for ax, (panel_title, rows) in zip(axes[0], panels, strict=True):
        ax.axhline(0.0, color="black", linewidth=0.9)
        ax.axhline(
            table.no_contact_travel_mm, color="0.45", linestyle=(0, (5, 3)), linewidth=1.2, label="no contact"
        )
        for k, i in enumerate(rows):
            color = cmap(k % 10)
            style = styles[(k // 10) % len(styles)]
            travel = table.travel_mm[i]
            ax.plot(forces, travel, color=color, linestyle=style, linewidth=1.4, label=table.object_names[i])
            seen = table.visible[i]
            ax.scatter(forces[seen], travel[seen], s=34, color=color, zorder=3)
            ax.scatter(
                forces[~seen],
                travel[~seen],
                s=34,
                facecolors="white",
                edgecolors=[color],
                linewidths=1.3,
                zorder=3,
            )
            slid = table.sliding[i]
            if np.any(slid):
                ax.scatter(forces[slid], travel[slid], s=60, marker="x", color=color, zorder=4)
        if forces.size > 1 and forces.max() / forces.min() >= 8.0:
            ax.set_xscale("log")
            ax.set_xticks(forces, [f"{f:g}" for f in forces])
            ax.minorticks_off()
        ax.set_xlabel("grip force F (N)")
        ax.set_title(panel_title)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best", ncol=2 if len(rows) > 6 else 1)
    axes[0][0].set_ylabel("predicted terminal travel $p^*_{n+N} - p_n$ (mm)\n< 0 closes, > 0 opens")
    marks = "filled: contact visible, hollow: frame not visible"
    if np.any(table.sliding):
        marks += ", x: slid under the load"
    default_title = (
        f"{Path(table.source).name}: predicted travel vs grip force at rest"
        f" (load {table.load_n:g} N, v {table.speed_mm_s:g} mm/s)\n{marks}"
    )
    fig.suptitle(title or default_title, fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    out = Path(path)
    atomic_write_bytes(out, buf.getvalue())
    return out
