"""The paper's Fig. 6 for any data set: p_slip against the external load per material, plus frames.

One point per trial (filled: measured slip; hollow: pseudo-label), a least-squares line per
material through the measured points, and a strip of one sample frame per material below. The
load axis is the force in N where the data set has it, else the authors' r = sqrt(dx^2 + dy^2) in mm.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from letac.config import atomic_write_bytes
from letac.datasets.labels import fit_load_line
from letac.datasets.records import GraspDataset
from letac.errors import DataError

__all__ = ["plot_dataset"]


def plot_dataset(dataset: GraspDataset, out_path: str | os.PathLike[str], *, title: str = "") -> Path:
    """Draw Fig. 6 (+ sample frames) of ``dataset`` into a PNG at ``out_path`` (written atomically)."""
    import io

    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    recs = dataset.records
    contact = [r for r in recs if r.in_contact and r.label_kind != "empty"]
    if not contact:
        raise DataError("the dataset has no contact frames to plot; collect or import some trials")
    use_force = all(np.isfinite(r.load_n) for r in contact)
    materials = sorted({r.material for r in contact})
    first_index: dict[str, int] = {}
    trials: dict[str, tuple[str, float, float, str, int]] = {}
    for i, r in enumerate(recs):
        if r.trial_id not in trials:
            load = r.load_n if use_force else r.load_r_mm
            trials[r.trial_id] = (r.material, load, r.p_slip_mm, r.label_kind, i)
        first_index.setdefault(r.material, i)
    n_cols = max(len(materials) + (1 if any(r.label_kind == "empty" for r in recs) else 0), 1)
    fig = plt.figure(figsize=(max(7.0, 2.0 * n_cols), 7.5))
    ax = fig.add_axes((0.1, 0.42, 0.62, 0.52))
    colors = plt.get_cmap("tab10")
    for m_i, material in enumerate(materials):
        pts = [v for v in trials.values() if v[0] == material]
        meas = np.array([(v[1], v[2]) for v in pts if v[3] == "measured"]).reshape(-1, 2)
        pseudo = np.array([(v[1], v[2]) for v in pts if v[3] == "pseudo"]).reshape(-1, 2)
        c = colors(m_i % 10)
        ax.scatter(meas[:, 0], meas[:, 1], s=14, color=c, label=f"{material} ({len(meas)} measured)")
        if len(pseudo):
            ax.scatter(
                pseudo[:, 0],
                pseudo[:, 1],
                s=14,
                facecolors="none",
                edgecolors=c,
                linewidths=0.8,
                label=f"{material} ({len(pseudo)} pseudo)",
            )
        if len(meas):
            line = fit_load_line(meas[:, 0], meas[:, 1], what=material)
            xs = np.linspace(
                0.0, float(np.nanmax(np.r_[meas[:, 0], pseudo[:, 0] if len(pseudo) else []])), 20
            )
            ax.plot(xs, [line.predict_mm(x) for x in xs], color=c, lw=1.2)
    ax.set_xlabel("external load F (N)" if use_force else "load r = sqrt(dx² + dy²) (mm)")
    ax.set_ylabel("p_slip (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.set_title(title or "p_slip against external load per material (cf. paper Fig. 6)", fontsize=10)
    samples = [(m, first_index[m]) for m in materials]
    empties = [i for i, r in enumerate(recs) if r.label_kind == "empty"]
    if empties:
        samples.append(("no contact", empties[0]))
    for j, (name, start) in enumerate(samples):
        tid = recs[start].trial_id
        idx = [i for i in range(start, min(start + 400, len(recs))) if recs[i].trial_id == tid]
        touching = [i for i in idx if recs[i].in_contact] or idx
        pick = touching[len(touching) // 2]
        sub = fig.add_axes((0.03 + j * 0.94 / len(samples), 0.03, 0.9 / len(samples), 0.28))
        sub.imshow(dataset.image(pick))
        r = recs[pick]
        sub.set_title(f"{name}\np={r.width_mm:.2f} p_slip={r.p_slip_mm:.2f}", fontsize=7)
        sub.axis("off")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    out = Path(out_path)
    atomic_write_bytes(out, buf.getvalue())
    return out
