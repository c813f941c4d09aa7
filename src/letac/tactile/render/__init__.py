"""The simulated GelSight (DESIGN.md section 6), one job per module:

* :mod:`~letac.tactile.render.config`: :class:`RenderConfig`, everything a synthetic frame
  depends on;
* :mod:`~letac.tactile.render.renderer`: :class:`GelSightRenderer`, the synthetic renderer
  (indentation, gel skirt, slope shading, marker field and dots, noise, ground truth);
* :mod:`~letac.tactile.render.stream`: :class:`GelSightStream`, the same frames incrementally;
* :mod:`~letac.tactile.render.profile`: :class:`SensorProfile`, a real sensor's appearance
  fitted from its frames, and its background bank;
* :mod:`~letac.tactile.render.sensor`: :class:`SimulatedGelSight`, the renderer the simulator
  uses (synthetic, or example-based on a profile);
* helpers: ``shapes`` (object surfaces), ``optics`` (lights, background, stamps), ``dots``
  (marker stamping), ``scene`` (static grasps for ``letac sim render``), ``truth`` (saving
  frames and ground truth), ``compare`` (the real-versus-simulated picture); its benchmark is
  :mod:`letac.bench.render`.
"""

from letac.tactile.render.config import RenderConfig
from letac.tactile.render.profile import BackgroundBank, SensorProfile, load_profile, save_profile
from letac.tactile.render.renderer import GelSightRenderer
from letac.tactile.render.sensor import SimulatedGelSight
from letac.tactile.render.stream import GelSightStream

__all__ = [
    "BackgroundBank",
    "GelSightRenderer",
    "GelSightStream",
    "RenderConfig",
    "SensorProfile",
    "SimulatedGelSight",
    "load_profile",
    "save_profile",
]
