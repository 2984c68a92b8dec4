"""The figures of a sampled-data run's own signals: each measured coordinate against the true one (where
the sensors change it), and each input's commanded against its sent (saturated) torque with the limit."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_sampled(res, folder: Path, title: str, plt, save_figure, shade=()) -> list[Path]:
    """measured_<coordinate>.png for every measured coordinate or nu that differs from the true one, and
    saturation.png (commanded and sent torque, the limits dashed); returns their paths. ``plt`` and
    ``save_figure``: run_figures' headless pyplot and its saver."""
    sig = res.signals
    out: list[Path] = []
    truths = {**{n: res.state(n) for n in res.state_names}}
    for key, meas in sig.items():
        if not key.endswith("_meas"):
            continue
        name = key[: -len("_meas")]
        true = truths.get(name)
        if true is None or np.array_equal(meas, true):
            continue
        fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7.4, 4.8), sharex=True)
        ax.plot(res.t, meas, color="C1", lw=0.8, label=f"{name} measured")
        ax.plot(res.t, true, color="C0", lw=1.2, label=f"{name} true")
        ax.set_title(f"{name}: measured and true — {title}", fontsize="medium")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
        ax2.plot(res.t, meas - true, color="C3", lw=0.8, label="measured − true")
        ax2.set(xlabel="t [s]")
        ax2.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
        for a in (ax, ax2):
            a.grid(alpha=0.3)
            for lo, hi in shade:
                if res.t[-1] > lo:
                    a.axvspan(lo, min(hi, res.t[-1]), color="0.92", zorder=0, lw=0)
        out.append(save_figure(fig, Path(folder) / f"measured_{name}.png"))
    limits = res.metrics.get("control", {}).get("torque_limit")
    cmd = [k for k in sig if k.endswith("_cmd")]
    if cmd:
        fig, axes = plt.subplots(len(cmd), 1, figsize=(7.4, 2.4 * len(cmd) + 0.6), sharex=True, squeeze=False)
        for i, key in enumerate(cmd):
            ax = axes[i, 0]
            name = key[: -len("_cmd")]
            c = sig[key]
            span = np.nanmax(np.abs(res.output(name))) if res.t.size else 1.0
            ax.plot(res.t, np.clip(c, -3 * span - 1e-12, 3 * span + 1e-12), color="C1", lw=0.8,
                    label=f"{name} commanded (clipped to the plot)")
            ax.plot(res.t, res.output(name), color="C0", lw=1.0, label=f"{name} sent")
            if limits:
                for s in (1, -1):
                    ax.axhline(s * limits[i], color="0.3", ls="--", lw=1.0)
            frac = res.metrics.get("saturation", {}).get(name, 0.0)
            ax.set_title(f"{name}: saturated {100 * frac:.1f} % of the samples", fontsize="small")
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
            ax.grid(alpha=0.3)
        axes[-1, 0].set(xlabel="t [s]")
        fig.suptitle(f"commanded and sent torque — {title}", fontsize="medium")
        out.append(save_figure(fig, Path(folder) / "saturation.png"))
    return out
