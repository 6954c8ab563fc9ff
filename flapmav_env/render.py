"""Rendering: ``rgb_array`` frames of the vehicle pose and recent trajectory, and
a plotting helper for episode time histories (in the style of Figs. 7.2–7.6)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def new_figure(**figure_kwargs: Any) -> Any:
    """A matplotlib ``Figure`` drawn by the Agg canvas, outside pyplot: the user's
    backend and pyplot's figure list stay untouched (no ``matplotlib.use``, nothing
    to close)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(**figure_kwargs)
    FigureCanvasAgg(fig)
    return fig


def _body_axes(state: np.ndarray) -> np.ndarray:
    """Columns: body x, y, z axes in inertial coordinates (R_I^B transposed)."""
    phi, theta, psi = state[3:6]
    sf, cf, st, ct, sp, cp = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta), np.sin(psi), np.cos(psi)
    r = np.array(
        [
            [cp * ct, sp * cf + cp * st * sf, sp * sf - cp * st * cf],
            [-sp * ct, cp * cf - sp * st * sf, cp * sf + sp * st * cf],
            [st, -ct * sf, ct * cf],
        ]
    )
    return r.T


def render_frame(
    trail: np.ndarray, info: dict[str, Any], size_px: tuple[int, int] = (480, 360)
) -> np.ndarray:
    """An RGB frame (H, W, 3) uint8: side (y–x) and top (y–z) views of the recent
    trajectory, the reference and the body axes (x up: red, z ventral: blue)."""
    dpi = 80
    fig = new_figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
    axes = fig.subplots(1, 2)
    state = np.asarray(info.get("state", np.zeros(12)))
    ref = np.asarray(info.get("reference", np.zeros(4)))
    body = _body_axes(state) * 0.05
    for ax, (i, j, names) in zip(
        axes, [(1, 0, ("y (m)", "x up (m)")), (1, 2, ("y (m)", "z (m)"))], strict=True
    ):
        if len(trail):
            ax.plot(trail[:, i], trail[:, j], "C0-", lw=1)
        ax.plot(ref[i], ref[j], "kx", ms=8)
        p = state[:3]
        ax.plot([p[i], p[i] + body[i, 0]], [p[j], p[j] + body[j, 0]], "r-", lw=2)
        ax.plot([p[i], p[i] + body[i, 2]], [p[j], p[j] + body[j, 2]], "b-", lw=2)
        span = max(
            0.15, float(np.abs(np.r_[trail[:, [i, j]].ravel() if len(trail) else [], p[[i, j]]]).max()) + 0.1
        )
        ax.set_xlim(p[i] - span, p[i] + span)
        ax.set_ylim(p[j] - span, p[j] + span)
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    fig.suptitle(f"t = {info.get('time_s', 0.0):.3f} s", fontsize=9)
    fig.tight_layout()
    fig.canvas.draw()
    frame = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    return frame


def plot_episode(infos: Sequence[dict[str, Any]], path: str | Path | None = None, title: str = "") -> Any:
    """Time histories of one episode from its step infos: positions vs references,
    attitude, tracking errors and the six inputs. Returns the figure (saved if `path`)."""
    t = np.array([i["time_s"] for i in infos])
    s = np.array([i["state"] for i in infos])
    r = np.array([i["reference"] for i in infos])
    u = np.array([i["inputs"] for i in infos])
    fig = new_figure(figsize=(8, 9))
    axes = fig.subplots(4, 1, sharex=True)
    for k, n in enumerate("xyz"):
        axes[0].plot(t, s[:, k], f"C{k}", label=n)
        axes[0].plot(t, r[:, k], f"C{k}--", lw=0.8)
    axes[0].set_ylabel("position (m)")
    for k, n in enumerate(["phi", "theta", "psi"]):
        axes[1].plot(t, s[:, 3 + k], f"C{k}", label=n)
    axes[1].plot(t, r[:, 3], "C0--", lw=0.8)
    axes[1].set_ylabel("attitude (rad)")
    for k, n in enumerate(["e_x", "e_y", "e_z"]):
        axes[2].plot(t, s[:, k] - r[:, k], f"C{k}", label=n)
    axes[2].set_ylabel("error (m)")
    for k, n in enumerate(["uRW", "uLW", "aRW1", "aLW1", "aRW2", "aLW2"]):
        axes[3].plot(t, u[:, k], f"C{k}", lw=0.8, label=n)
    axes[3].set_ylabel("inputs")
    axes[3].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=100)
    return fig
