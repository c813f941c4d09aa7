"""Episodes in Rerun: every tick of a grasp on one timeline, live or from the records.

:class:`RerunLogger` takes the loop's tick records and frames (``run_episode(on_tick=...)`` while
an episode runs, or :func:`log_episode` afterwards) and logs, on the ``tick`` (sequence) and
``time`` (seconds) timelines:

    tactile/image                   the tactile frame (JPEG-compressed), on each new frame
    tactile/markers                 tracked marker centres (px), on each new frame
    tactile/displacement            marker displacement arrows from the reference position, drawn
                                    ``DISPLACEMENT_GAIN`` times longer than they are
    tactile/contact                 the contact mask (segmentation image, class 1 = contact)
    tactile/contact_area_px, tactile/marker_signal_px          c and d the controller saw
    gripper/width_mm/{measured,sent,true,plan_end}             width (true: simulator; plan_end:
                                                               the MPC's planned width N steps ahead)
    gripper/speed_mm_s/measured, gripper/force_n/{measured,true}
    world/slip_mm, world/tangential_load_n                     simulator truth
    mpc/plan/delta_width_mm         bar chart over the horizon: planned width minus the measured
                                    width (mm) against the time ahead (ms): < 0 closes, > 0 opens
    mpc/plan/speed_mm_s             bar chart of the planned speeds over the horizon
    mpc/qp_us, mpc/qp_iterations, mpc/active_bounds            solver time, iterations, how many box
                                                               limits the plan touches
    mpc/status                      text: the QP status when it is not "optimal", and the names of
                                    the active bounds when they change
    events                          text: watchdog and safety events of the tick, and the
                                    simulator's hand-over, trajectory start, slip start/stop, drop
                                    and breakage as they happen; at the end the arm trajectory's
                                    strokes (start and end of each) at their ticks, and the outcome

Targets (:func:`open_recording`): a path ending in ``.rrd`` (written when the logger closes,
atomically), ``spawn`` (start a local viewer), or a viewer's address (``rerun+http://HOST:PORT/proxy``).
rerun-sdk is optional (``pip install 'letac[viz]'``, or ``make extras``); it is imported here only.
"""

from __future__ import annotations

import math
import os
import uuid
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from letac.errors import DataError, InputError
from letac.outputs import claim_output_files
from letac.runtime.loop import EpisodeRecord, TickRecord
from letac.types import TactileFrame

__all__ = [
    "DISPLACEMENT_GAIN",
    "ENTITY_PATHS",
    "RerunLogger",
    "RrdTarget",
    "default_blueprint",
    "import_rerun",
    "log_episode",
    "log_outcome",
    "log_trajectory_phases",
    "open_recording",
]

#: Marker displacement arrows are drawn this many times longer than the displacement (px / px).
DISPLACEMENT_GAIN = 3.0
#: Every entity path the logger may write (documented above; the tests read them back).
ENTITY_PATHS: tuple[str, ...] = (
    "tactile/image",
    "tactile/markers",
    "tactile/displacement",
    "tactile/contact",
    "tactile/contact_area_px",
    "tactile/marker_signal_px",
    "gripper/width_mm/measured",
    "gripper/width_mm/sent",
    "gripper/width_mm/true",
    "gripper/width_mm/plan_end",
    "gripper/speed_mm_s/measured",
    "gripper/force_n/measured",
    "gripper/force_n/true",
    "world/slip_mm",
    "world/tangential_load_n",
    "mpc/plan/delta_width_mm",
    "mpc/plan/speed_mm_s",
    "mpc/qp_us",
    "mpc/qp_iterations",
    "mpc/active_bounds",
    "mpc/status",
    "events",
)
#: Simulator status flags whose rising (and, for sliding, falling) edges become events.
_WORLD_EDGES: tuple[tuple[str, str, str | None], ...] = (
    ("hand_holding", "hand-over: the hand let go, the gripper holds the object alone", None),
    ("trajectory_started", "arm trajectory started", None),
    ("sliding", "slip started", "slip stopped"),
    ("dropped", "object dropped", None),
    ("broken", "object broken (crushed)", None),
)
_WARN_EVENTS = ("slip started", "object dropped", "object broken (crushed)")


def import_rerun() -> Any:
    """The ``rerun`` module, or a one-line DataError naming the install command."""
    try:
        import rerun as rr
    except ImportError:
        raise DataError(
            "Rerun is not installed; install the viewer extra with `pip install 'letac[viz]'` "
            "(or `make extras` in a checkout)"
        ) from None
    return rr


def _finite(x: float) -> bool:
    return isinstance(x, float | int) and math.isfinite(float(x))


class RrdTarget:
    """An .rrd file written to a temporary name (``tmp``) and renamed to ``path`` on close."""

    def __init__(self, path: Path, force: bool) -> None:
        claim_output_files(path, force=force, flag="file")
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")


def default_blueprint() -> Any:
    """The layout the recordings open with: the tactile view and the events on the left; width,
    force and slip against time in the middle; the MPC's plan over its horizon on the right."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="tactile", name="tactile: frame, markers x3, contact"),
                rrb.TextLogView(origin="/", contents=["events", "mpc/status"], name="events"),
                row_shares=[3, 2],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="gripper/width_mm", name="width (mm)"),
                rrb.TimeSeriesView(origin="gripper/force_n", name="grip force (N)"),
                rrb.TimeSeriesView(origin="world", name="slip (mm), load (N)"),
            ),
            rrb.Vertical(
                rrb.BarChartView(
                    origin="mpc/plan/delta_width_mm", name="MPC plan: width - now (mm) vs ms ahead"
                ),
                rrb.BarChartView(origin="mpc/plan/speed_mm_s", name="MPC plan: speed (mm/s) vs ms ahead"),
                rrb.TimeSeriesView(
                    origin="/",
                    contents=[
                        "mpc/qp_us",
                        "mpc/active_bounds",
                        "tactile/contact_area_px",
                        "tactile/marker_signal_px",
                    ],
                    name="QP us, active bounds, c, d",
                ),
            ),
            column_shares=[4, 4, 3],
        ),
        rrb.TimePanel(timeline="time"),
        collapse_panels=True,
    )


def open_recording(
    target: str | os.PathLike[str], *, name: str, force: bool = False
) -> tuple[Any, RrdTarget | None]:
    """A Rerun ``RecordingStream`` sending to ``target`` and the .rrd file it writes (None for a
    viewer). ``target``: ``FILE.rrd``, ``spawn`` or ``rerun+http://HOST:PORT/proxy``."""
    rr = import_rerun()
    text = str(target)
    rec = rr.RecordingStream("letac", recording_id=f"{name}-{uuid.uuid4().hex[:8]}")
    if text.endswith(".rrd"):
        out = RrdTarget(Path(text), force)
        rec.save(str(out.tmp), default_blueprint=default_blueprint())
        return rec, out
    if text == "spawn":
        rec.spawn(default_blueprint=default_blueprint())
        return rec, None
    if text.startswith(("rerun://", "rerun+http://", "rerun+https://")):
        rec.connect_grpc(text, default_blueprint=default_blueprint())
        return rec, None
    raise InputError(
        f"--rerun {text!r}: give a FILE.rrd, 'spawn' (a local viewer) or a viewer address "
        "rerun+http://HOST:PORT/proxy"
    )


class RerunLogger:
    """Logs ticks (:class:`~letac.runtime.loop.TickRecord`) and frames to a Rerun recording.

    ``reference_image`` is the no-contact frame the markers and contact are measured against
    (default: the first frame logged). Use as ``run_episode(..., on_tick=logger.log_tick)``, then
    :meth:`close`; or :func:`log_episode` for a finished episode.
    """

    def __init__(
        self,
        target: str | os.PathLike[str],
        *,
        name: str = "episode",
        reference_image: NDArray[np.uint8] | None = None,
        force: bool = False,
    ) -> None:
        from letac.tactile.features import TactileFeatureStream

        self.rr = import_rerun()
        self.rec, self._rrd = open_recording(target, name=name, force=force)
        self.rrd_path = self._rrd.path if self._rrd is not None else None
        self._features = TactileFeatureStream()
        self._reference = reference_image
        self._ready = False
        self._last_seq: int | None = None
        self._world: dict[str, float] = {}
        self._bounds: tuple[str, ...] = ()
        self._held = False
        self.ticks_logged = 0
        self.frames_logged = 0
        self._log_static()

    def _log_static(self) -> None:
        rr = self.rr
        self.rec.log(
            "tactile/contact",
            rr.AnnotationContext(
                [
                    rr.AnnotationInfo(id=0, label="no contact", color=(0, 0, 0, 0)),
                    rr.AnnotationInfo(id=1, label="contact", color=(255, 64, 32, 110)),
                ]
            ),
            static=True,
        )
        styles = {
            "gripper/width_mm/measured": ((31, 119, 180), "measured"),
            "gripper/width_mm/sent": ((255, 127, 14), "sent"),
            "gripper/width_mm/true": ((44, 160, 44), "true (sim)"),
            "gripper/width_mm/plan_end": ((148, 103, 189), "planned, end of horizon"),
            "gripper/force_n/measured": ((31, 119, 180), "reading"),
            "gripper/force_n/true": ((44, 160, 44), "true (sim)"),
        }
        for path, (color, label) in styles.items():
            self.rec.log(path, rr.SeriesLines(colors=[color], names=[label]), static=True)

    def _reset_features(self, image: NDArray[np.uint8]) -> None:
        try:
            self._features.reset(self._reference if self._reference is not None else image)
            self._ready = True
        except Exception:
            self._ready = False

    def _scalar(self, path: str, value: float) -> None:
        if _finite(value):
            self.rec.log(path, self.rr.Scalars(float(value)))

    def _event(self, text: str, level: str = "INFO") -> None:
        self.rec.log("events", self.rr.TextLog(text, level=level))

    def log_frame(self, frame: TactileFrame) -> None:
        """The frame, its tracked markers with displacement arrows and the contact mask."""
        rr = self.rr
        image = np.asarray(frame.image)
        if not self._ready:
            self._reset_features(image)
        self.rec.log("tactile/image", rr.Image(image).compress(jpeg_quality=90))
        self.frames_logged += 1
        if not self._ready:
            return
        try:
            self._features.update(image, frame.time_s)
        except Exception:
            return
        tracking = self._features.last_tracking
        if tracking is not None and tracking.ok:
            ok = np.asarray(tracking.valid, dtype=bool)
            pos = np.asarray(tracking.positions_px, dtype=np.float64)[ok]
            disp = np.asarray(tracking.displacement_px, dtype=np.float64)[ok]
            self.rec.log("tactile/markers", rr.Points2D(pos, radii=1.5, colors=(20, 20, 20)))
            self.rec.log(
                "tactile/displacement",
                rr.Arrows2D(origins=pos - disp, vectors=disp * DISPLACEMENT_GAIN, colors=(0, 200, 255)),
            )
        mask = self._features.last_contact_mask
        if mask is not None:
            import cv2

            h, w = image.shape[:2]
            full = cv2.resize(mask.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST)
            self.rec.log("tactile/contact", rr.SegmentationImage(full))

    def _log_world_events(self, world: Mapping[str, float]) -> None:
        for key, rise, fall in _WORLD_EDGES:
            if key not in world:
                continue
            now = bool(world[key] > 0.5)
            before = self._world.get(key)
            was = None if before is None else bool(before > 0.5)
            if key == "hand_holding":
                if was is True and not now:
                    self._event(rise)
            elif was is not None and now != was:
                if now:
                    self._event(rise, "WARN" if rise in _WARN_EVENTS else "INFO")
                elif fall is not None:
                    self._event(fall)
        self._world = dict(world)

    def log_tick(self, tick: TickRecord, frame: TactileFrame | None = None) -> None:
        """Everything about one tick (and its frame, when it is a new one)."""
        rr = self.rr
        self.rec.set_time("tick", sequence=int(tick.tick))
        if _finite(tick.time_s):
            self.rec.set_time("time", duration=float(tick.time_s))
        if frame is not None and frame.seq != self._last_seq:
            self._last_seq = frame.seq
            self.log_frame(frame)
        self._scalar("tactile/contact_area_px", tick.contact_area_px)
        self._scalar("tactile/marker_signal_px", tick.marker_signal_px)
        self._scalar("gripper/width_mm/measured", tick.width_mm)
        self._scalar("gripper/width_mm/sent", tick.sent_width_mm)
        self._scalar("gripper/speed_mm_s/measured", tick.speed_mm_s)
        self._scalar("gripper/force_n/measured", tick.force_n)
        world = tick.world
        self._scalar("gripper/width_mm/true", world.get("width_mm", math.nan))
        self._scalar("gripper/force_n/true", world.get("true_force_n", math.nan))
        self._scalar("world/slip_mm", world.get("slip_mm", math.nan))
        self._scalar("world/tangential_load_n", world.get("tangential_load_n", math.nan))
        self._scalar("mpc/qp_us", tick.diagnostics.get("qp_us", math.nan))
        self._scalar("mpc/qp_iterations", tick.diagnostics.get("qp_iterations", math.nan))
        plan = tick.plan
        if plan is not None:
            widths = np.asarray(plan.widths_mm, dtype=np.float64)
            if widths.size and _finite(tick.width_mm):
                ahead_ms = np.arange(1, widths.size + 1) * plan.dt_s * 1e3
                bar_ms = [0.8 * plan.dt_s * 1e3]
                self.rec.log(
                    "mpc/plan/delta_width_mm",
                    rr.BarChart(widths - tick.width_mm, abscissa=ahead_ms, widths=bar_ms),
                )
                speeds = np.asarray(plan.speeds_mm_s, dtype=np.float64)
                if speeds.size == widths.size:
                    self.rec.log("mpc/plan/speed_mm_s", rr.BarChart(speeds, abscissa=ahead_ms, widths=bar_ms))
                self._scalar("gripper/width_mm/plan_end", float(widths[-1]))
            self._scalar("mpc/active_bounds", float(len(plan.active_bounds)))
            if plan.status != "optimal":
                self.rec.log("mpc/status", rr.TextLog(f"QP {plan.status}", level="WARN"))
            if plan.active_bounds != self._bounds:
                text = ", ".join(plan.active_bounds) or "none"
                self.rec.log("mpc/status", rr.TextLog(f"active bounds: {text}", level="INFO"))
                self._bounds = plan.active_bounds
        for event in tick.events:
            self._event(event, "WARN")
        if tick.held != self._held:
            self._event(
                "holding (watchdog)" if tick.held else "control resumed", "WARN" if tick.held else "INFO"
            )
            self._held = tick.held
        self._log_world_events(world)
        self.ticks_logged += 1

    def log_text(self, text: str) -> None:
        """A free-form line in ``events`` at the current tick (e.g. the episode's outcome)."""
        self._event(text)

    def abort(self) -> None:
        """Stop logging after a failure: disconnect and delete the unfinished .rrd (if any)."""
        try:
            self.rec.disconnect()
        finally:
            if self._rrd is not None:
                self._rrd.tmp.unlink(missing_ok=True)

    def close(self) -> Path | None:
        """Flush; for an .rrd target, move the file into place. Returns the .rrd path (or None)."""
        self.rec.flush()
        self.rec.disconnect()
        if self._rrd is not None:
            os.replace(self._rrd.tmp, self._rrd.path)
            return self._rrd.path
        return None


def log_episode(
    logger: RerunLogger, episode: EpisodeRecord, frames: Sequence[TactileFrame] | Iterable[TactileFrame] = ()
) -> None:
    """Log a finished episode: its ticks, with ``frames`` (default: ``episode.frames``) matched to
    the ticks by frame ``seq`` (frames kept in the order they first appeared)."""
    by_seq: dict[int, TactileFrame] = {f.seq: f for f in (frames or episode.frames)}
    for tick in episode.ticks:
        logger.log_tick(tick, by_seq.get(tick.frame_seq))
    log_outcome(logger, episode)


def log_trajectory_phases(logger: RerunLogger, episode: EpisodeRecord) -> int:
    """The arm trajectory's strokes (its phases) as events at the ticks they start and end, from the
    episode's ``trajectory`` and ``trajectory_start_s`` (simulated episodes); returns how many."""
    name = episode.meta.get("trajectory")
    start = episode.meta.get("trajectory_start_s")
    if not isinstance(name, str) or not isinstance(start, int | float) or not episode.ticks:
        return 0
    from letac.runtime.sim_run import make_trajectory

    strokes = make_trajectory(name).strokes
    times = np.array([t.time_s for t in episode.ticks])
    logged = 0
    for i, stroke in enumerate(strokes, start=1):
        dx, dy, dz = (1e3 * d for d in stroke.delta_m)
        for at, what in (
            (
                stroke.start_s,
                f"arm stroke {i}/{len(strokes)} starts: ({dx:.0f}, {dy:.0f}, {dz:.0f}) mm "
                f"in {stroke.duration_s:.2f} s",
            ),
            (stroke.start_s + stroke.duration_s, f"arm stroke {i}/{len(strokes)} ends"),
        ):
            t = float(start) + at
            k = int(np.searchsorted(times, t))
            if k >= len(times):
                continue  # the episode ended (dropped) before this phase
            logger.rec.set_time("tick", sequence=int(episode.ticks[k].tick))
            logger.rec.set_time("time", duration=t)
            logger.log_text(what)
            logged += 1
    last = episode.ticks[-1]
    logger.rec.set_time("tick", sequence=int(last.tick))
    logger.rec.set_time("time", duration=float(last.time_s))
    return logged


def log_outcome(logger: RerunLogger, episode: EpisodeRecord) -> None:
    """After an episode: the arm trajectory's phases at their ticks, then the simulated episode's
    outcome (held, drop or broken, and the slip) as the last event."""
    log_trajectory_phases(logger, episode)
    final = episode.meta.get("final_status") or {}
    if final:
        failure = final.get("failure") or "held"
        logger.log_text(f"episode end: {failure}, slip {float(final.get('slip_mm') or 0.0):.2f} mm")
