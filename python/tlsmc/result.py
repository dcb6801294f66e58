"""The result of one run: its record's signals as NumPy arrays, Table 3 metrics, figures, saving."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from tlsmc import _tlsmc
from tlsmc.windows import TABLE3_WINDOW

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["MCAP_CHANNELS", "MCAP_GAINS", "Metrics", "Result"]

FloatArray = NDArray[np.float64]

#: Per-joint signals of a run, in the order they are saved (``t`` comes first, gains last).
SIGNALS: tuple[str, ...] = tuple(n for n in _tlsmc.SIGNALS if n != "t")

#: The MCAP channels of :meth:`Result.save_mcap`: one per signal family, each message one sample
#: (``t`` and each signal as a list over the joints). ``/gains`` holds the controller's gains.
MCAP_CHANNELS: dict[str, tuple[str, ...]] = {
    "/state": ("theta", "theta_dot", "theta_measured", "theta_dot_measured"),
    "/reference": ("theta_d", "e"),
    "/command": ("tau", "tau_d"),
    "/sliding": ("s", "tde"),
}
MCAP_GAINS = "/gains"


@dataclass(frozen=True)
class Metrics:
    """The metrics of a run over a time window, per joint (formulas: docs/metrics.md; the same
    numbers a :func:`tlsmc.run_batch` row holds)."""

    ma_deg: FloatArray
    """Maximum absolute tracking error (Table 3's MA), degrees."""
    rms_deg: FloatArray
    """Root-mean-square tracking error (Table 3's RMS), degrees."""
    samples: int
    """Samples inside the window."""
    window: tuple[float, float]
    iae_deg_s: FloatArray
    """Integral of the absolute tracking error, degree-seconds."""
    tau_rms: FloatArray
    """Root-mean-square applied torque (control effort), N·m."""
    chattering: FloatArray
    """Total variation of the applied torque per second, N·m/s."""
    saturation: FloatArray
    """Fraction of samples with the torque at the actuator limit."""
    recovery_s: FloatArray
    """Seconds from the end of the first disturbance pulse until the error is back in its band
    (NaN: no pulse; inf: not recovered within the run)."""

    def to_dict(self) -> dict[str, list[float]]:
        """``{"ma_deg": [...], "rms_deg": [...]}``, Table 3's two, with plain floats (for JSON)."""
        return {"ma_deg": [float(v) for v in self.ma_deg], "rms_deg": [float(v) for v in self.rms_deg]}

    def to_full_dict(self) -> dict[str, list[float]]:
        """Every per-joint metric by name, with plain floats (NaN and inf as floats)."""
        return {name: [float(v) for v in getattr(self, name)] for name in _tlsmc.METRIC_NAMES}


class Result:
    """The result of one run of one controller through one scenario: its record (every sample,
    :attr:`record`) as NumPy arrays, with its metrics, figures and files.

    Arrays have shape ``(samples, joints)``; ``t`` has shape ``(samples,)``. Row ``k`` is time
    ``t[k] = k * ts``. ``theta``/``theta_dot`` are the true plant state, ``theta_measured`` and
    ``theta_dot_measured`` what the controller saw, ``e = theta - theta_d``, ``tau`` the torque
    applied over ``[t, t + ts)``, ``tau_d`` the disturbance, ``s`` the sliding variable (PPPD:
    its transformed error), ``tde`` the time-delay estimate, and ``gains`` the adapted gains by
    name.

    The arrays are the run's own memory, not copies: NumPy views of the record
    (:attr:`record`) that keep it alive, and read-only (``np.shares_memory(result.e,
    result.record.signal("e"))``; writing raises ``ValueError``). Copy one to change it:
    ``result.e.copy()``.
    """

    t: FloatArray
    theta: FloatArray
    theta_dot: FloatArray
    theta_measured: FloatArray
    theta_dot_measured: FloatArray
    theta_d: FloatArray
    e: FloatArray
    tau: FloatArray
    tau_d: FloatArray
    s: FloatArray
    tde: FloatArray

    def __init__(self, record: _tlsmc.Record, scenario: str) -> None:
        #: The run's record as the core made it (what an error's ``record`` holds, too).
        self.record = record
        self.scenario = scenario
        self.controller: str = record.controller
        self.joints: int = record.joints
        self.gain_names: tuple[str, ...] = tuple(record.gain_names)
        # The record's own arrays (no copy; read-only).
        self.t = np.asarray(record.signal("t"))
        for name in SIGNALS:
            setattr(self, name, np.asarray(record.signal(name)))
        self.gains: dict[str, FloatArray] = {g: np.asarray(record.signal(g)) for g in self.gain_names}

    def __len__(self) -> int:
        return len(self.t)

    def __repr__(self) -> str:
        joints = "1 joint" if self.joints == 1 else f"{self.joints} joints"
        return f"<Result {self.scenario}/{self.controller}: {len(self)} samples, {joints}>"

    def signal(self, name: str) -> FloatArray:
        """One signal or gain by name (``"e"``, ``"tau"``, ``"K0"``, …)."""
        if name == "t":
            return self.t
        if name in SIGNALS:
            value: FloatArray = getattr(self, name)
            return value
        if name in self.gains:
            return self.gains[name]
        gains = ", ".join(self.gain_names)
        raise _tlsmc.ParameterError(
            f"parameter `name` = {name!r}: must be t, one of {', '.join(SIGNALS)}, or a gain ({gains})"
        )

    def signals(self) -> dict[str, FloatArray]:
        """All signals by name, gains included."""
        out = {"t": self.t}
        out.update({n: getattr(self, n) for n in SIGNALS})
        out.update(self.gains)
        return out

    def metrics(self, window: tuple[float, float] = TABLE3_WINDOW) -> Metrics:
        """Every metric over ``window[0] <= t <= window[1]`` (MA and RMS in degrees, …; see
        :class:`Metrics`).

        Raises
        ------
        ParameterError
            If the window is not finite, is reversed, or holds no samples.
        """
        lo, hi = (float(window[0]), float(window[1]))
        m = self.record.metrics((lo, hi))
        per_joint = {name: m[name] for name in _tlsmc.METRIC_NAMES}
        return Metrics(samples=int(m["samples"]), window=(lo, hi), **per_joint)

    def plot(self, **kwargs: Any) -> Figure:
        """The standard four-panel figure (tracking, error, torque, gains); see
        :func:`tlsmc.plotting.plot_result` for the keywords."""
        from tlsmc.plotting import plot_result

        return plot_result(self, **kwargs)

    def _columns(self) -> tuple[list[str], FloatArray]:
        names = ["t"]
        cols = [self.t[:, None]]
        for n, arr in [(n, getattr(self, n)) for n in SIGNALS] + list(self.gains.items()):
            names += [f"{n}_{j + 1}" for j in range(self.joints)]
            cols.append(arr)
        return names, np.hstack(cols)

    def save_csv(self, path: str | os.PathLike[str]) -> None:
        """One row per sample, one column per signal and joint (``theta_1``, ``K0_2``, …)."""
        names, data = self._columns()
        np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")

    def save_mcap(self, path: str | os.PathLike[str]) -> None:
        """Writes the run as an MCAP file (the robotics log format) that PlotJuggler and Foxglove open
        directly: one channel per signal family (:data:`MCAP_CHANNELS`, and ``/gains``), JSON
        messages with a JSON schema, one message per sample stamped with the sample time, and the
        scenario, controller and units as metadata. Needs the optional ``mcap`` package
        (``pip install 'tlsmc[mcap]'``).

        Raises
        ------
        ImportError
            If ``mcap`` is not installed.
        """
        try:
            from mcap.writer import Writer
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Result.save_mcap needs the optional `mcap` package: pip install 'tlsmc[mcap]'") from e
        import json

        from tlsmc._tlsmc import __version__

        channels = {**MCAP_CHANNELS, MCAP_GAINS: self.gain_names}
        arrays = {**{n: getattr(self, n) for n in SIGNALS}, **self.gains}
        units = {
            "t": "s",
            "theta": "rad",
            "theta_dot": "rad/s",
            "theta_measured": "rad",
            "theta_dot_measured": "rad/s",
            "theta_d": "rad",
            "e": "rad",
            "tau": "N·m",
            "tau_d": "N·m",
            "s": "rad/s (PPPD: its transformed error, no unit)",
            "tde": "rad/s²",
        }
        with open(path, "wb") as f:
            w = Writer(f)
            w.start(profile="", library=f"tlsmc {__version__}")
            ids = {}
            for topic, names in channels.items():
                props = {
                    n: {"type": "array", "items": {"type": "number"}, "description": units.get(n, "")} for n in names
                }
                schema = {
                    "type": "object",
                    "title": f"tlsmc{topic.replace('/', '.')}",
                    "properties": {"t": {"type": "number", "description": "s"}, **props},
                }
                sid = w.register_schema(
                    name=f"tlsmc{topic.replace('/', '.')}", encoding="jsonschema", data=json.dumps(schema).encode()
                )
                ids[topic] = w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
            meta = {"scenario": self.scenario, "controller": self.controller, "joints": str(self.joints)}
            meta["gains"] = ",".join(self.gain_names)
            meta["units"] = json.dumps(units, ensure_ascii=False)
            w.add_metadata("tlsmc", meta)
            lists = {n: a.tolist() for n, a in arrays.items()}
            for k, t in enumerate(self.t.tolist()):
                stamp = round(t * 1e9)
                for topic, names in channels.items():
                    msg = {"t": t, **{n: lists[n][k] for n in names}}
                    w.add_message(
                        ids[topic], log_time=stamp, data=json.dumps(msg).encode(), publish_time=stamp, sequence=k
                    )
            w.finish()  # type: ignore[no-untyped-call]  # mcap leaves finish() unannotated

    def save_bag(self, path: str | os.PathLike[str], joint_names: list[str] | None = None) -> None:
        """Writes the run as a rosbag2 folder (``metadata.yaml`` + MCAP, CDR; what ``ros2 bag info``
        and ``ros2 bag play`` read): ``/joint_states`` (JointState: ``theta``, ``theta_dot``,
        ``tau``), ``/joint_states_measured`` (``theta_measured``, ``theta_dot_measured``),
        ``/reference`` (JointState, position ``theta_d``), and Float64MultiArray topics
        ``/effort_controller/commands`` (``tau``), ``/tracking_error`` (``e``), ``/disturbance``
        (``tau_d``), ``/sliding`` (``s``), ``/tde`` and ``/gains/<name>``; one message per sample,
        logged at the sample time (docs/ros2.md). ``joint_names`` default to ``joint_1``….
        ``path`` must be new or an empty folder. Needs ``pip install 'tlsmc[ros2]'``.
        """
        import json

        from tlsmc._tlsmc import __version__
        from tlsmc.rosbag import BagData, write_bag

        names = joint_names if joint_names is not None else [f"joint_{j + 1}" for j in range(self.joints)]
        arrays = {
            "/effort_controller/commands": self.tau,
            "/tracking_error": self.e,
            "/disturbance": self.tau_d,
            "/sliding": self.s,
            "/tde": self.tde,
        }
        arrays.update({f"/gains/{g}": v for g, v in self.gains.items()})
        custom = {
            "tlsmc": __version__,
            "scenario": self.scenario,
            "controller": self.controller,
            "joints": str(self.joints),
            "gains": ",".join(self.gain_names),
            "units": json.dumps(
                {"position": "rad", "velocity": "rad/s", "effort": "N·m", "/tracking_error": "rad", "/tde": "rad/s²"},
                ensure_ascii=False,
            ),
        }
        data = BagData(
            t=self.t,
            joint_names=names,
            joint_states={
                "/joint_states": (self.theta, self.theta_dot, self.tau),
                "/joint_states_measured": (self.theta_measured, self.theta_dot_measured, None),
                "/reference": (self.theta_d, None, None),
            },
            arrays=arrays,
            custom_data=custom,
        )
        write_bag(path, data)

    def save_npz(self, path: str | os.PathLike[str]) -> None:
        """Every signal under its name (gains as ``gain_<name>``), plus ``scenario`` and
        ``controller``. A folder is refused (numpy would write ``folder.npz`` beside it)."""
        if os.path.isdir(path):
            raise IsADirectoryError(f"save_npz: {os.fspath(path)!r} is a directory: give a file name (name.npz)")
        arrays: dict[str, Any] = {"t": self.t}
        arrays.update({n: getattr(self, n) for n in SIGNALS})
        arrays.update({f"gain_{g}": v for g, v in self.gains.items()})
        arrays["scenario"] = np.array(self.scenario)
        arrays["controller"] = np.array(self.controller)
        np.savez_compressed(path, **arrays)
