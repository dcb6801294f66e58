"""Figures: one run (``plot_result``) and the paper's comparison figures (Figs. 3–9, 11–15).

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot, so nothing
here touches a GUI or global state; save it with :func:`save_figure` (PNG and SVG) or
``fig.savefig(path)``.

One style throughout: angles and errors in degrees, every axis labelled with its unit, symbols in
mathtext, one legend per figure below the axes (never over the data), the same colour for a
controller in every figure. Long signals are drawn as their min/max envelope per pixel column
(:func:`envelope`), which looks the same as every sample and keeps vector files small.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from tlsmc.windows import TABLE3_WINDOW

if TYPE_CHECKING:
    # Annotations only: result.py imports this module (lazily) to plot, not the other way round.
    from tlsmc.result import FloatArray, Result

__all__ = [
    "COLORS",
    "GAINS",
    "envelope",
    "peak_envelope",
    "plot_boundary_layer",
    "plot_disturbance",
    "plot_errors",
    "plot_gains",
    "plot_long_run_error",
    "plot_long_run_gains",
    "plot_references",
    "plot_result",
    "plot_sliding",
    "plot_torques",
    "save_figure",
]

#: One colour per controller, the same in every figure.
COLORS = {"RLTDE": "tab:orange", "PPPD": "tab:green", "MLTDE": "tab:purple", "Proposed": "tab:blue"}

#: Each adapted gain's symbol (mathtext), unit and the factor from the record's SI value to the
#: plotted one (PPPD's bound ρ is plotted in degrees like every angle).
GAINS: dict[str, tuple[str, str, float]] = {
    "K0": (r"$K_0$", r"s$^{-1}$", 1.0),
    "K1": (r"$K_1$", r"s$^{-1}$", 1.0),
    "K2": (r"$K_2$", r"rad/s$^2$", 1.0),
    "Kc2": (r"$\hat{k}_{c2}$", r"rad/s$^2$", 1.0),
    "M_bar": (r"$\bar{M}$", r"kg$\cdot$m$^2$", 1.0),
    "rho": (r"$\rho$", "deg", float(np.rad2deg(1.0))),
}

#: Controllers with a sliding variable ``s`` (PPPD records its transformed error instead).
SLIDING = ("RLTDE", "MLTDE", "Proposed")

Results = Mapping[str, "Result"]

_MAX_POINTS = 3000
_GRID: dict[str, Any] = {"alpha": 0.3, "lw": 0.6}


def _figure(rows: int, cols: int, *, width: float = 10.0, height: float = 2.3) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(width, height * rows + 1.0), layout="constrained")
    axes = np.asarray(fig.subplots(rows, cols, squeeze=False, sharex="col"))
    for ax in axes.flat:
        ax.grid(True, **_GRID)
        ax.tick_params(labelsize="small")
    return fig, axes


def _title(fig: Figure, title: str) -> None:
    fig.suptitle(title, fontsize="large", fontweight="bold")


def _legend(fig: Figure, labels: Sequence[str], colors: Sequence[str | None], styles: Sequence[str] = ()) -> None:
    """One legend for the whole figure, in a row below the axes (clear of the data and the title)."""
    handles = [Line2D([], [], color=c, lw=2, ls=(styles[i] if i < len(styles) else "-")) for i, c in enumerate(colors)]
    fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 6), frameon=False)


def save_figure(fig: Figure, path: str | os.PathLike[str], *, formats: Sequence[str] = ("png", "svg")) -> list[Path]:
    """Writes ``fig`` once per format beside each other (``path`` with each suffix); returns the
    files. PNG at 110 dpi for screens, SVG for print and zooming."""
    stem = Path(path).with_suffix("")
    out = []
    for fmt in formats:
        p = stem.with_suffix(f".{fmt}")
        fig.savefig(p, dpi=110, metadata={"Date": None} if fmt == "svg" else None)
        out.append(p)
    return out


def envelope(t: FloatArray, y: FloatArray, max_points: int = _MAX_POINTS) -> tuple[FloatArray, FloatArray]:
    """``(t, y)`` thinned to its minimum and maximum in each of ``max_points // 2`` equal slices:
    a line drawn through them covers exactly the pixels the full signal would."""
    n = len(t)
    if n <= max_points:
        return t, y
    buckets = max_points // 2
    size = n // buckets
    m = buckets * size
    yb = y[:m].reshape(buckets, size)
    base = np.arange(buckets) * size
    i_min = base + np.argmin(yb, axis=1)
    i_max = base + np.argmax(yb, axis=1)
    idx = np.sort(np.concatenate([i_min, i_max, np.arange(m, n)]))
    return t[idx], y[idx]


def peak_envelope(t: FloatArray, y: FloatArray, width: float) -> tuple[FloatArray, FloatArray]:
    """``max |y|`` over consecutive windows of ``width`` seconds, at each window's centre: the
    level an error or sliding variable stays under, readable on a log axis where the zero
    crossings of the raw signal would be spikes to -inf."""
    if len(t) < 2:
        return t, np.abs(y)
    dt = float(t[1] - t[0])
    size = max(1, round(width / dt))
    buckets = len(t) // size
    if buckets == 0:
        return t, np.abs(y)
    m = buckets * size
    peaks = np.abs(y[:m]).reshape(buckets, size).max(axis=1)
    centres = t[:m].reshape(buckets, size).mean(axis=1)
    return centres, peaks


def _window(t: FloatArray, lo: float, hi: float) -> np.ndarray:
    return np.asarray((t >= lo - 1e-9) & (t <= hi + 1e-9))


def _deg(x: FloatArray) -> FloatArray:
    return np.rad2deg(x)


def _line(ax: Axes, t: FloatArray, y: FloatArray, **kw: object) -> None:
    tt, yy = envelope(t, y)
    ax.plot(tt, yy, **kw)  # type: ignore[arg-type]


def _log_floor(ax: Axes, values: Sequence[FloatArray]) -> None:
    """A log axis spanning the data (zeros left out) with a little room at both ends."""
    pos = np.concatenate([v[v > 0] for v in values]) if values else np.array([])
    if pos.size:
        ax.set_ylim(pos.min() / 2, pos.max() * 2)


def _gain_label(name: str) -> str:
    symbol, unit, _ = GAINS.get(name, (name, "", 1.0))
    return f"{symbol} ({unit})" if unit else symbol


def _gain_values(name: str, values: FloatArray) -> FloatArray:
    return values * GAINS.get(name, ("", "", 1.0))[2]


def plot_result(result: Result, *, title: str | None = None) -> Figure:
    """One run: tracking (deg), peak tracking error per 20 ms (deg, log scale), applied torque
    (N·m), sliding variable and each adapted gain with its unit; one column per joint."""
    n = result.joints
    rows = 4 + len(result.gain_names)
    fig, axes = _figure(rows, n, width=4.8 * n + 1.5, height=1.7)
    t = result.t
    sliding_label = r"$\varepsilon$ (PPPD, no unit)" if result.controller == "PPPD" else "$s$ (rad/s)"
    color = COLORS.get(result.controller, "tab:blue")
    for j in range(n):
        ax = axes[0, j]
        _line(ax, t, _deg(result.theta_d[:, j]), color="k", ls="--", lw=1.0)
        _line(ax, t, _deg(result.theta[:, j]), color=color, lw=1.0)
        ax.set_title(f"joint {j + 1}", fontsize="medium")
        ax.set_ylabel(r"$\theta$ (deg)")
        tp, p = peak_envelope(t, _deg(result.e[:, j]), 0.02)
        axes[1, j].plot(tp, p, color=color, lw=0.8)
        axes[1, j].set_yscale("log")
        _log_floor(axes[1, j], [p])
        axes[1, j].set_ylabel("max $|e|$ per 20 ms\n(deg, log)")
        _line(axes[2, j], t, result.tau[:, j], color=color, lw=0.6)
        axes[2, j].set_ylabel(r"$\tau$ (N$\cdot$m)")
        _line(axes[3, j], t, result.s[:, j], color=color, lw=0.6)
        axes[3, j].set_ylabel(sliding_label)
        for i, g in enumerate(result.gain_names):
            _line(axes[4 + i, j], t, _gain_values(g, result.gains[g][:, j]), color=color, lw=1.0)
            axes[4 + i, j].set_ylabel(_gain_label(g))
        axes[-1, j].set_xlabel("time (s)")
    _legend(fig, [r"reference $\theta_d$", rf"{result.controller}: $\theta$"], ["k", color], ["--", "-"])
    _title(fig, title or f"{result.scenario}: {result.controller}")
    return fig


def plot_references(result: Result, *, title: str = "Reference signals") -> Figure:
    """The desired joint angles of a scenario, in degrees (Fig. 3)."""
    n = result.joints
    fig, axes = _figure(1, 1, height=3.0)
    ax: Axes = axes[0, 0]
    colors = [f"C{j}" for j in range(n)]
    for j in range(n):
        ax.plot(result.t, _deg(result.theta_d[:, j]), lw=1.5, color=colors[j])
    ax.set_xlabel("time (s)")
    ax.set_ylabel("desired angle (deg)")
    _legend(fig, [rf"$\theta_{{{j + 1}d}}$" for j in range(n)], colors)
    _title(fig, title)
    return fig


def plot_errors(
    results: Results,
    *,
    transient: tuple[float, float] = (0.0, 2.0),
    steady: tuple[float, float] = TABLE3_WINDOW,
    peak_window: float = 0.02,
    title: str = "Control errors",
) -> Figure:
    """Tracking errors of several controllers (Figs. 4, 7, 11), one row per joint:
    (a) the error over the ``transient`` window, linear, in degrees;
    (b) its peak ``max |e|`` per ``peak_window`` seconds over the ``steady`` window on a log axis,
    so a 0.01° error and a 1° error are both readable in one panel."""
    first = next(iter(results.values()))
    n = first.joints
    fig, axes = _figure(n, 2, width=11.0, height=2.8)
    for j in range(n):
        ax_a: Axes = axes[j, 0]
        ax_b: Axes = axes[j, 1]
        peaks = []
        for name, r in results.items():
            c = COLORS.get(name)
            w = _window(r.t, *transient)
            _line(ax_a, r.t[w], _deg(r.e[w, j]), lw=1.0, color=c)
            w = _window(r.t, *steady)
            tp, p = peak_envelope(r.t[w], _deg(r.e[w, j]), peak_window)
            ax_b.plot(tp, p, lw=1.2, color=c)
            peaks.append(p)
        ax_b.set_yscale("log")
        _log_floor(ax_b, peaks)
        ax_a.set_ylabel(f"$e_{j + 1}$ (deg)")
        ax_b.set_ylabel(rf"max $|e_{j + 1}|$ per {peak_window * 1e3:g} ms (deg)")
        if j == 0:
            ax_a.set_title(f"(a) transient, {transient[0]:g}–{transient[1]:g} s", fontsize="medium")
            ax_b.set_title(f"(b) steady state, {steady[0]:g}–{steady[1]:g} s, log scale", fontsize="medium")
    for col in range(2):
        axes[n - 1, col].set_xlabel("time (s)")
    _legend(fig, list(results), [COLORS.get(c, "k") for c in results])
    _title(fig, title)
    return fig


def plot_sliding(
    results: Results,
    *,
    transient: tuple[float, float] = (0.0, 2.0),
    peak_window: float = 0.02,
    title: str = "Sliding variable",
) -> Figure:
    """The sliding variable ``s`` (rad/s) of the sliding-mode controllers (PPPD has none), one row
    per joint: (a) ``s`` over the ``transient`` window; (b) its peak ``max |s|`` per
    ``peak_window`` seconds over the whole run on a log axis."""
    chosen = {c: r for c, r in results.items() if c in SLIDING}
    if not chosen:
        raise ValueError("parameter `results`: needs at least one of " + ", ".join(SLIDING))
    n = next(iter(chosen.values())).joints
    fig, axes = _figure(n, 2, width=11.0, height=2.8)
    for j in range(n):
        peaks = []
        for name, r in chosen.items():
            c = COLORS.get(name)
            w = _window(r.t, *transient)
            _line(axes[j, 0], r.t[w], r.s[w, j], lw=1.0, color=c)
            tp, p = peak_envelope(r.t, r.s[:, j], peak_window)
            axes[j, 1].plot(tp, p, lw=1.0, color=c)
            peaks.append(p)
        axes[j, 1].set_yscale("log")
        _log_floor(axes[j, 1], peaks)
        axes[j, 0].set_ylabel(f"$s_{j + 1}$ (rad/s)")
        axes[j, 1].set_ylabel(rf"max $|s_{j + 1}|$ per {peak_window * 1e3:g} ms (rad/s)")
    axes[0, 0].set_title(f"(a) transient, {transient[0]:g}–{transient[1]:g} s", fontsize="medium")
    axes[0, 1].set_title("(b) whole run, log scale", fontsize="medium")
    for col in range(2):
        axes[n - 1, col].set_xlabel("time (s)")
    _legend(fig, list(chosen), [COLORS.get(c, "k") for c in chosen])
    _title(fig, title)
    return fig


def plot_gains(results: Results, *, title: str = "Gain learning", controllers: Sequence[str] | None = None) -> Figure:
    """Adapted gains of several controllers with their units, one row per gain, one column per
    joint (Figs. 5, 8, 12)."""
    chosen = [(c, r) for c, r in results.items() if controllers is None or c in controllers]
    rows = [(c, g) for c, r in chosen for g in r.gain_names]
    n = chosen[0][1].joints
    fig, axes = _figure(len(rows), n, width=5.0 * n + 1.5, height=1.6)
    for i, (c, g) in enumerate(rows):
        r = results[c]
        for j in range(n):
            ax: Axes = axes[i, j]
            _line(ax, r.t, _gain_values(g, r.gains[g][:, j]), lw=1.2, color=COLORS.get(c))
            ax.set_ylabel(_gain_label(g))
            if i == 0:
                ax.set_title(f"joint {j + 1}", fontsize="medium")
    for j in range(n):
        axes[len(rows) - 1, j].set_xlabel("time (s)")
    names = [c for c, _ in chosen]
    _legend(fig, names, [COLORS.get(c, "k") for c in names])
    _title(fig, title)
    return fig


def plot_disturbance(result: Result, *, title: str = "Disturbance torque") -> Figure:
    """The disturbance torque of a run, per joint (Fig. 6)."""
    fig, axes = _figure(1, 1, height=3.0)
    ax: Axes = axes[0, 0]
    colors = [f"C{j}" for j in range(result.joints)]
    for j in range(result.joints):
        _line(ax, result.t, result.tau_d[:, j], lw=1.5, color=colors[j])
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$\tau_d$ (N$\cdot$m)")
    _legend(fig, [rf"$\tau_{{d{j + 1}}}$" for j in range(result.joints)], colors)
    _title(fig, title)
    return fig


def plot_torques(results: Results, *, zoom: tuple[float, float] = (7.0, 7.1), title: str = "Control torques") -> Figure:
    """Applied torques of several controllers (Figs. 9, 13): one row per controller; per joint the
    whole run (the ``zoom`` window shaded) and the ``zoom`` window sample by sample, where
    chattering and its absence can be told apart."""
    names = list(results)
    n = results[names[0]].joints
    fig = Figure(figsize=(5.5 * n + 1.5, 1.6 * len(names) + 1.2), layout="constrained")
    axes = np.asarray(fig.subplots(len(names), 2 * n, squeeze=False, width_ratios=[2, 1] * n))
    for i, c in enumerate(names):
        r = results[c]
        color = COLORS.get(c)
        for j in range(n):
            full: Axes = axes[i, 2 * j]
            near: Axes = axes[i, 2 * j + 1]
            _line(full, r.t, r.tau[:, j], lw=0.6, color=color)
            full.axvspan(*zoom, color="0.85", zorder=0)
            w = _window(r.t, *zoom)
            near.step(r.t[w], r.tau[w, j], where="post", lw=0.9, color=color)
            full.set_ylabel(rf"{c}" "\n" rf"$\tau_{j + 1}$ (N$\cdot$m)")
            for ax in (full, near):
                ax.grid(True, **_GRID)
                ax.tick_params(labelsize="small")
                if i < len(names) - 1:
                    ax.tick_params(labelbottom=False)
            if i == 0:
                full.set_title(f"joint {j + 1}, whole run", fontsize="medium")
                near.set_title(f"zoom {zoom[0]:g}–{zoom[1]:g} s", fontsize="medium")
            if i == len(names) - 1:
                full.set_xlabel("time (s)")
                near.set_xlabel("time (s)")
    for j in range(2 * n):
        col = axes[:, j]
        for ax in col[1:]:
            ax.sharex(col[0])
    _legend(fig, names, [COLORS.get(c, "k") for c in names])
    _title(fig, title)
    return fig


def plot_boundary_layer(
    plain: Result,
    layer: Result,
    *,
    phi: float,
    steady: tuple[float, float] = TABLE3_WINDOW,
    zoom: tuple[float, float] = (7.0, 7.1),
    peak_window: float = 0.02,
    title: str = "Boundary layer",
) -> Figure:
    """The same controller with ``sgn(s)`` and with the boundary layer ``sat(s/φ)``: (a) peak
    error per ``peak_window`` (log, deg), (b) torque in the ``zoom`` window, (c) the sliding
    variable in the ``zoom`` window with the layer's edges ``±φ``. Joint 1 only."""
    fig, axes = _figure(1, 3, width=13.0, height=3.2)
    a, b, c = axes[0]
    styles = {"sgn(s)": ("tab:red", plain), rf"sat(s/{phi:g})": ("tab:blue", layer)}
    peaks = []
    for color, r in styles.values():
        w = _window(r.t, *steady)
        tp, p = peak_envelope(r.t[w], _deg(r.e[w, 0]), peak_window)
        a.plot(tp, p, color=color, lw=1.2)
        peaks.append(p)
        w = _window(r.t, *zoom)
        b.step(r.t[w], r.tau[w, 0], where="post", color=color, lw=0.9)
        c.step(r.t[w], r.s[w, 0], where="post", color=color, lw=0.9)
    a.set_yscale("log")
    _log_floor(a, peaks)
    for edge in (phi, -phi):
        c.axhline(edge, color="0.4", ls=":", lw=1)
    a.set_ylabel(rf"max $|e_1|$ per {peak_window * 1e3:g} ms (deg)")
    b.set_ylabel(r"$\tau_1$ (N$\cdot$m)")
    c.set_ylabel("$s_1$ (rad/s)")
    a.set_title(f"(a) error, {steady[0]:g}–{steady[1]:g} s, log scale", fontsize="medium")
    b.set_title(f"(b) torque, {zoom[0]:g}–{zoom[1]:g} s", fontsize="medium")
    c.set_title(r"(c) sliding variable, layer $\pm\phi$ dotted", fontsize="medium")
    for ax in axes[0]:
        ax.set_xlabel("time (s)")
    _legend(fig, [f"{plain.controller}, {k}" for k in styles], [v[0] for v in styles.values()])
    _title(fig, title)
    return fig


def _shade_pulses(ax: Axes, result: Result) -> None:
    """Shades the intervals where a disturbance acts, so reactions can be told from the rest."""
    on = np.any(result.tau_d != 0, axis=1).astype(np.int8)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on, [0]])))
    t = np.append(result.t, result.t[-1] + (result.t[1] - result.t[0] if len(result.t) > 1 else 0.0))
    for lo, hi in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(t[lo], t[hi], color="tab:red", alpha=0.15, lw=0, zorder=0)


def plot_long_run_error(result: Result, *, title: str = "Long-run control error") -> Figure:
    """Tracking error (deg) and disturbance torque of a long run (Fig. 14)."""
    fig, axes = _figure(2, 1, width=11.0, height=2.6)
    color = COLORS.get(result.controller)
    for j in range(result.joints):
        _line(axes[0, 0], result.t, _deg(result.e[:, j]), lw=0.6, color=color)
        _line(axes[1, 0], result.t, result.tau_d[:, j], lw=0.8, color="tab:red")
    _shade_pulses(axes[0, 0], result)
    axes[0, 0].set_ylabel("$e_1$ (deg)")
    axes[1, 0].set_ylabel(r"$\tau_{d1}$ (N$\cdot$m)")
    axes[1, 0].set_xlabel("time (s)")
    _legend(fig, [f"{result.controller}: error", "disturbance (shaded above while it acts)"], [color or "k", "tab:red"])
    _title(fig, title)
    return fig


def plot_long_run_gains(result: Result, *, title: str = "Long-run gain adaptation") -> Figure:
    """Every adapted gain of a long run with its unit, the disturbance pulses shaded (Fig. 15)."""
    fig, axes = _figure(len(result.gain_names), 1, width=11.0, height=1.9)
    color = COLORS.get(result.controller)
    for i, g in enumerate(result.gain_names):
        ax: Axes = axes[i, 0]
        for j in range(result.joints):
            _line(ax, result.t, _gain_values(g, result.gains[g][:, j]), lw=0.8, color=color)
        _shade_pulses(ax, result)
        ax.set_ylabel(_gain_label(g))
    axes[-1, 0].set_xlabel("time (s)")
    _legend(fig, [result.controller, "disturbance pulse acting"], [color or "k", "#f4c7c7"])
    _title(fig, title)
    return fig
