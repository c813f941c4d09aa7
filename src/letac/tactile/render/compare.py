"""Real versus simulated GelSight frames, side by side, for the four training blocks.

:func:`real_vs_sim_picture` builds the picture in ``docs/images/real_vs_sim.png``: the top row
holds real frames of the LeTac-MPC authors' data (no contact, 3D-printed rigid block, hard rubber,
soft rubber, gel), the bottom row our renderer's frames of the catalogue blocks at the same image
geometry (:meth:`RenderConfig.letac_dataset_224`), pressed by the contact law of
:mod:`letac.physics.contact` at a typical grip force. The real frame of each material is the
"typical" one: among candidate frames, the one whose contrast against the mean no-contact frame
is the median. Nothing in the simulated row is fitted to these frames beyond the renderer's
default optics constants.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from letac.config import atomic_write_bytes
from letac.errors import DataError
from letac.outputs import claim_output_files
from letac.physics.objects import ObjectSpec, load_catalogue
from letac.tactile.render.config import RenderConfig
from letac.tactile.render.renderer import GelSightRenderer
from letac.tactile.render.scene import patch_at_force
from letac.types import ContactPatch

__all__ = ["MATERIALS", "block_patch", "real_vs_sim_picture", "typical_real_frame"]

#: (authors' folder prefix, catalogue object, column label)
MATERIALS: tuple[tuple[str, str | None, str], ...] = (
    ("empty", None, "no contact"),
    ("3D_printing", "rigid_block", "3D print (rigid)"),
    ("hard_rubber", "hard_rubber", "hard rubber"),
    ("soft_rubber", "soft_rubber", "soft rubber"),
    ("gel", "gel_block", "gel"),
)


def _read_rgb(path: Path) -> NDArray[np.uint8]:
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise DataError(f"{path}: cannot read the image; check the data folder")
    return np.ascontiguousarray(bgr[:, :, ::-1])


def _frames(real_dir: Path, prefix: str, limit: int) -> list[Path]:
    folders = sorted(
        p for p in real_dir.iterdir() if p.is_dir() and (p.name == prefix or p.name.startswith(prefix + "_"))
    )
    if prefix != "empty":
        folders = [p for p in folders if p.name != "empty"]
    paths: list[Path] = []
    for folder in folders:
        for trial in sorted(folder.iterdir()):
            if trial.is_dir():
                first = sorted(trial.glob("*.jpg"))[:1]
                paths.extend(first)
    step = max(len(paths) // limit, 1)
    return paths[::step][:limit]


def typical_real_frame(
    real_dir: Path, prefix: str, reference: NDArray[np.float64], candidates: int = 25
) -> NDArray[np.uint8]:
    """The real frame of one material whose contrast against ``reference`` is the median."""
    paths = _frames(real_dir, prefix, candidates)
    if not paths:
        raise DataError(f"{real_dir}: no frames for {prefix!r}; point --real-dir at the authors' data")
    images = [_read_rgb(p) for p in paths]
    contrast = [
        float(np.percentile(np.abs(im.astype(np.float64) - reference).max(axis=2), 95)) for im in images
    ]
    order = np.argsort(contrast)
    return images[int(order[len(order) // 2])]


def block_patch(
    obj: ObjectSpec, force_n: float, centre_mm: tuple[float, float], load_fraction: float = 0.4
) -> ContactPatch:
    """The gel contact of a catalogue object at grip force ``force_n`` with a tangential load.

    The load is ``load_fraction`` of the grasp's friction capacity, along +x (partial slip, as
    during the authors' loading); see :func:`letac.tactile.render.scene.patch_at_force`.
    """
    load = load_fraction * force_n * (obj.mu_gel + obj.mu_dummy)
    grasp = patch_at_force(obj, force_n, tangential_load_n=load, direction_deg=0.0, centre_mm=centre_mm)
    if grasp.patch is None:
        raise DataError(f"{obj.name}: no contact at {force_n} N; use a positive grip force")
    return grasp.patch


def _label(image: NDArray[np.uint8], text: str) -> NDArray[np.uint8]:
    out = image.copy()
    cv2.rectangle(out, (0, 0), (out.shape[1], 22), (0, 0, 0), thickness=-1)
    cv2.putText(out, text, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def real_vs_sim_picture(
    real_dir: str | Path,
    out_path: str | Path,
    *,
    force_n: float = 15.0,
    centre_mm: tuple[float, float] = (0.0, -3.0),
    scale: float = 1.5,
    config: RenderConfig | None = None,
    force: bool = False,
) -> Path:
    """Write the real-vs-simulated picture (PNG) and return its path.

    ``centre_mm`` places the block face so that one rounded edge crosses the view, as in the
    real frames; ``force_n`` is the grip force. Refuses to overwrite ``out_path`` unless ``force``.
    """
    real = Path(real_dir)
    out = Path(out_path)
    if not real.is_dir():
        raise DataError(f"{real}: no such folder; point it at the authors' data (letac-real-dev)")
    claim_output_files(out, force=force)
    cfg = config if config is not None else RenderConfig.letac_dataset_224()
    renderer = GelSightRenderer(cfg)
    empty_paths = _frames(real, "empty", 25)
    reference = np.mean([_read_rgb(p).astype(np.float64) for p in empty_paths], axis=0)
    catalogue = load_catalogue()
    top: list[NDArray[np.uint8]] = []
    bottom: list[NDArray[np.uint8]] = []
    for prefix, name, label in MATERIALS:
        real_img = typical_real_frame(real, prefix, reference)
        if name is None:
            sim_img = renderer.reference_frame().image
        else:
            obj = catalogue[name]
            patch = block_patch(obj, force_n, centre_mm)
            sim_img = renderer.render(patch, seq=1).image
        size = (round(real_img.shape[1] * scale), round(real_img.shape[0] * scale))
        real_big = np.asarray(cv2.resize(real_img, size, interpolation=cv2.INTER_CUBIC), dtype=np.uint8)
        top.append(_label(real_big, f"real: {label}"))
        sim_big = np.asarray(cv2.resize(sim_img, size, interpolation=cv2.INTER_CUBIC), dtype=np.uint8)
        bottom.append(_label(sim_big, f"sim: {name or label}"))
    gap = np.full((top[0].shape[0], 4, 3), 255, dtype=np.uint8)
    rows = [np.hstack([x for img in row for x in (img, gap)][:-1]) for row in (top, bottom)]
    picture = np.vstack([rows[0], np.full((4, rows[0].shape[1], 3), 255, dtype=np.uint8), rows[1]])
    ok, data = cv2.imencode(".png", cv2.cvtColor(picture, cv2.COLOR_RGB2BGR))
    if not ok:
        raise DataError(f"{out}: PNG encoding failed")
    atomic_write_bytes(out, data.tobytes())
    return out
