"""Figures: one run (``plot_result``) and the paper's comparison figures (Figs. 3–9, 11–15).

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot, so nothing
here touches a GUI or global state; save it with ``fig.savefig(path)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from tlsmc.result import FloatArray, Result

__all__ = [
    "COLORS",
    "plot_disturbance",
    "plot_errors",
    "plot_gains",
    "plot_long_run_error",
    "plot_long_run_gains",
    "plot_references",
    "plot_result",
    "plot_torques",
]

#: One colour per controller, the same in every figure.
COLORS = {"RLTDE": "tab:orange", "PPPD": "tab:green", "MLTDE": "tab:purple", "Proposed": "tab:blue"}

Results = Mapping[str, Result]


def _figure(rows: int, cols: int, *, width: float = 9.0, height: float = 2.4) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(width, height * rows + 0.6), layout="constrained")
    axes = np.asarray(fig.subplots(rows, cols, squeeze=False))
    return fig, axes


def _window(t: FloatArray, lo: float, hi: float) -> np.ndarray:
    return np.asarray((t >= lo - 1e-9) & (t <= hi + 1e-9))


def _deg(x: FloatArray) -> FloatArray:
    return np.rad2deg(x)


def plot_result(result: Result, *, title: str | None = None) -> Figure:
    """Tracking, tracking error (deg), applied torque and adapted gains of one run."""
    n = result.joints
    fig, axes = _figure(4, n, width=4.5 * n + 1.0)
    t = result.t
    for j in range(n):
        ax = axes[0, j]
        ax.plot(t, result.theta_d[:, j], "k--", lw=1, label=r"$\theta_d$")
        ax.plot(t, result.theta[:, j], lw=1, label=r"$\theta$")
        ax.set_title(f"joint {j + 1}")
        ax.set_ylabel("angle (rad)")
        ax.legend(loc="upper right", fontsize="small")
        axes[1, j].plot(t, _deg(result.e[:, j]), lw=1)
        axes[1, j].set_ylabel("error (deg)")
        axes[2, j].plot(t, result.tau[:, j], lw=0.8)
        axes[2, j].set_ylabel("torque (N·m)")
        for g, values in result.gains.items():
            axes[3, j].plot(t, values[:, j], lw=1, label=g)
        axes[3, j].set_ylabel("gain")
        axes[3, j].set_xlabel("time (s)")
        if result.gains:
            axes[3, j].legend(loc="upper right", fontsize="small")
    fig.suptitle(title or f"{result.scenario}: {result.controller}")
    return fig


def plot_references(result: Result, *, title: str = "Reference signals") -> Figure:
    """The desired joint angles of a scenario (Fig. 3)."""
    n = result.joints
    fig, axes = _figure(1, 1, height=3.0)
    ax: Axes = axes[0, 0]
    for j in range(n):
        ax.plot(result.t, _deg(result.theta_d[:, j]), lw=1.2, label=rf"$\theta_{{{j + 1}d}}$")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angle (deg)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.suptitle(title)
    return fig


def plot_errors(
    results: Results,
    *,
    transient: tuple[float, float] = (0.0, 2.0),
    steady: tuple[float, float] = (5.0, 8.0),
    title: str = "Control errors",
) -> Figure:
    """Tracking errors of several controllers: (a) the transient window, (b) the steady window
    (Figs. 4, 7, 11). One row per joint."""
    first = next(iter(results.values()))
    n = first.joints
    fig, axes = _figure(n, 2, width=10.0, height=2.8)
    for j in range(n):
        for col, (lo, hi), tag in ((0, transient, "(a) transient"), (1, steady, "(b) steady state")):
            ax: Axes = axes[j, col]
            for name, r in results.items():
                w = _window(r.t, lo, hi)
                ax.plot(r.t[w], _deg(r.e[w, j]), lw=1, color=COLORS.get(name), label=name)
            ax.set_title(f"{tag}, joint {j + 1}", fontsize="medium")
            ax.set_ylabel("error (deg)")
            ax.grid(alpha=0.3)
        axes[j, 0].legend(fontsize="small")
    for col in range(2):
        axes[n - 1, col].set_xlabel("time (s)")
    fig.suptitle(title)
    return fig


def plot_gains(results: Results, *, title: str = "Gain learning", controllers: Sequence[str] | None = None) -> Figure:
    """Adapted gains of several controllers, one row per gain, one column per joint
    (Figs. 5, 8, 12)."""
    chosen = [(c, r) for c, r in results.items() if controllers is None or c in controllers]
    rows = [(c, g) for c, r in chosen for g in r.gain_names]
    n = chosen[0][1].joints
    fig, axes = _figure(len(rows), n, width=4.8 * n + 1.0, height=1.9)
    for i, (c, g) in enumerate(rows):
        r = results[c]
        for j in range(n):
            ax: Axes = axes[i, j]
            ax.plot(r.t, r.gains[g][:, j], lw=1, color=COLORS.get(c))
            ax.set_ylabel(f"{c} {g}", fontsize="small")
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(f"joint {j + 1}")
    for j in range(n):
        axes[len(rows) - 1, j].set_xlabel("time (s)")
    fig.suptitle(title)
    return fig


def plot_disturbance(result: Result, *, title: str = "Disturbance torque") -> Figure:
    """The disturbance torque of a run, per joint (Fig. 6)."""
    fig, axes = _figure(1, 1, height=3.0)
    ax: Axes = axes[0, 0]
    for j in range(result.joints):
        ax.plot(result.t, result.tau_d[:, j], lw=1.2, label=rf"$\tau_{{d{j + 1}}}$")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("torque (N·m)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.suptitle(title)
    return fig


def plot_torques(results: Results, *, title: str = "Control torques") -> Figure:
    """Applied torques of several controllers, one row per controller, one column per joint
    (Figs. 9, 13)."""
    names = list(results)
    n = results[names[0]].joints
    fig, axes = _figure(len(names), n, width=4.8 * n + 1.0, height=1.9)
    for i, c in enumerate(names):
        r = results[c]
        for j in range(n):
            ax: Axes = axes[i, j]
            ax.plot(r.t, r.tau[:, j], lw=0.6, color=COLORS.get(c))
            ax.set_ylabel(f"{c} (N·m)", fontsize="small")
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(f"joint {j + 1}")
    for j in range(n):
        axes[len(names) - 1, j].set_xlabel("time (s)")
    fig.suptitle(title)
    return fig


def plot_long_run_error(result: Result, *, title: str = "Long-run control error") -> Figure:
    """Tracking error and disturbance of a long run (Fig. 14)."""
    fig, axes = _figure(2, 1, width=10.0, height=2.6)
    for j in range(result.joints):
        axes[0, 0].plot(result.t, _deg(result.e[:, j]), lw=0.6, label=f"joint {j + 1}")
        axes[1, 0].plot(result.t, result.tau_d[:, j], lw=0.8)
    axes[0, 0].set_ylabel("error (deg)")
    axes[1, 0].set_ylabel("disturbance (N·m)")
    axes[1, 0].set_xlabel("time (s)")
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{title} ({result.controller})")
    return fig


def plot_long_run_gains(result: Result, *, title: str = "Long-run gain adaptation") -> Figure:
    """Every adapted gain of a long run (Fig. 15)."""
    fig, axes = _figure(len(result.gain_names), 1, width=10.0, height=2.2)
    for i, g in enumerate(result.gain_names):
        ax: Axes = axes[i, 0]
        for j in range(result.joints):
            ax.plot(result.t, result.gains[g][:, j], lw=0.8)
        ax.set_ylabel(g)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle(f"{title} ({result.controller})")
    return fig
