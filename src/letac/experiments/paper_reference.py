"""The paper's published results (Xu & She, LeTac-MPC, T-RO 2024, Sec. V), for side-by-side tables.

Numbers are copied from the paper's Table "daily objects grasping and transportation" (mean +- std
grip force in N after stabilisation, or the failure) and its success-rate table (shaking and
collision, out of 10 trials). They are reference data, never inputs to any controller.
"""

from __future__ import annotations

from dataclasses import dataclass

from letac.physics.objects import DAILY_OBJECTS

__all__ = ["DAILY_OBJECTS", "PAPER_CONTROLLERS", "PAPER_DAILY_FORCE", "PAPER_SUCCESS", "PaperCell"]

PAPER_CONTROLLERS: tuple[str, ...] = ("letac", "mpc", "pd", "open-loop")


@dataclass(frozen=True, slots=True)
class PaperCell:
    """One cell of the paper's force table: a mean +- std in N, or a failure kind."""

    mean_n: float | None = None
    std_n: float | None = None
    failure: str | None = None

    def text(self) -> str:
        """The cell as the paper prints it."""
        if self.failure is not None:
            return self.failure
        return f"{self.mean_n:.2f} ± {self.std_n:.2f} N"


def _c(mean: float, std: float) -> PaperCell:
    return PaperCell(mean_n=mean, std_n=std)


FORCE_LIMIT = PaperCell(failure="force limit")
DROP = PaperCell(failure="drop")
BROKEN = PaperCell(failure="broken")

PAPER_DAILY_FORCE: dict[str, dict[str, PaperCell]] = {
    "letac": {
        "avocado": _c(5.53, 1.48),
        "bagel": _c(5.32, 1.63),
        "box_of_beads": _c(5.36, 1.57),
        "cracker": _c(4.44, 1.30),
        "onion_ring": _c(4.89, 1.34),
        "oreo": _c(4.67, 1.43),
        "egg": _c(5.43, 1.42),
        "mushroom": _c(4.52, 1.51),
        "tomato": _c(5.02, 1.70),
        "banana": _c(5.89, 1.68),
    },
    "mpc": {
        "avocado": _c(5.79, 1.33),
        "bagel": FORCE_LIMIT,
        "box_of_beads": _c(7.04, 1.82),
        "cracker": _c(5.47, 1.29),
        "onion_ring": _c(6.46, 1.55),
        "oreo": _c(5.82, 1.37),
        "egg": _c(5.28, 1.34),
        "mushroom": _c(5.31, 1.40),
        "tomato": _c(7.42, 1.66),
        "banana": _c(9.23, 1.80),
    },
    "pd": {
        "avocado": _c(5.96, 1.40),
        "bagel": FORCE_LIMIT,
        "box_of_beads": _c(7.85, 2.00),
        "cracker": _c(6.88, 1.50),
        "onion_ring": _c(5.83, 1.37),
        "oreo": _c(6.69, 1.46),
        "egg": _c(4.53, 1.22),
        "mushroom": _c(5.78, 1.44),
        "tomato": FORCE_LIMIT,
        "banana": _c(8.17, 1.85),
    },
    "open-loop": {
        "avocado": _c(10.22, 2.02),
        "bagel": _c(7.11, 1.85),
        "box_of_beads": DROP,
        "cracker": _c(9.92, 1.88),
        "onion_ring": BROKEN,
        "oreo": _c(7.78, 1.89),
        "egg": _c(13.65, 2.86),
        "mushroom": _c(7.02, 1.75),
        "tomato": _c(7.55, 1.77),
        "banana": _c(7.35, 1.83),
    },
}

#: Successes out of 10 trials (paper's success-rate table).
PAPER_SUCCESS: dict[str, dict[str, int]] = {
    "shaking": {"letac": 8, "mpc": 10, "pd": 10, "open-loop": 2},
    "collision": {"letac": 10, "mpc": 10, "pd": 10, "open-loop": 3},
}
