# Hand-written stubs of the Rust extension (crates/tlsmc-py); checked by `python -m mypy.stubtest tlsmc._tlsmc`.
import os
from collections.abc import Callable, Sequence
from typing import Any, ClassVar, Final, final

import numpy as np
from numpy.typing import NDArray
from typing_extensions import disjoint_base

_Array = NDArray[np.float64]
_PerJoint = float | Sequence[float] | NDArray[Any]
_Vector = Sequence[float] | NDArray[Any] | float

__all__ = [
    "BUILTIN",
    "CONTROLLERS",
    "CONTROLLER_CLASSES",
    "EXIT_NOT_IN_CONTROL",
    "EXIT_OUTPUT_FAILED",
    "EXIT_STATUS",
    "FRAME_LEN",
    "LOG_COLUMNS",
    "LOOP_DEPRECATED",
    "LOOP_OPTIONS",
    "MAX_DELAY",
    "MAX_JOINTS",
    "MAX_NAME",
    "MAX_PPR",
    "MAX_RECORD_BYTES",
    "MAX_SUBSTEPS",
    "MAX_WORKERS",
    "METRIC_NAMES",
    "MLTDE",
    "PPPD",
    "PROTOCOL_VERSION",
    "RLTDE",
    "SCENARIO_OPTIONS",
    "SIGNALS",
    "STATUS_DROPPED",
    "STATUS_ENDED",
    "STATUS_NO_COMMAND",
    "STATUS_TORQUE_LIMITED",
    "STATUS_WATCHDOG",
    "TABLE3_WINDOW",
    "TARGET_DEPRECATED",
    "TARGET_OPTIONS",
    "WINDOW_RULE",
    "Arm",
    "Controller",
    "DivergedError",
    "Frame",
    "FrameError",
    "FrameKey",
    "InputError",
    "JointOne",
    "Limits",
    "LinkWatchdog",
    "LogChannels",
    "LoopState",
    "NumericalError",
    "ParameterError",
    "Proposed",
    "PulseTrain",
    "RawScenario",
    "Record",
    "ScenarioError",
    "Sensor",
    "Sinusoid",
    "StartupError",
    "Stop",
    "StreamDecoder",
    "Target",
    "TlsmcError",
    "TwoLink",
    "__version__",
    "builtin",
    "check_baud",
    "check_priority",
    "cli_help",
    "crc32",
    "decode",
    "encode_command",
    "encode_state",
    "log_columns",
    "make_realtime",
    "records_bytes",
    "reseal",
    "rt_mode",
    "run_batch",
    "run_loop",
    "search_space",
    "set_simd_path",
    "simd_path",
    "window_bounds",
    "write_loop_mcap",
]

__version__: Final[str]
MAX_JOINTS: Final[int]
MAX_WORKERS: Final[int]
EXIT_STATUS: Final[dict[str, int]]
EXIT_NOT_IN_CONTROL: Final[int]
EXIT_OUTPUT_FAILED: Final[int]
MAX_RECORD_BYTES: Final[float]
MAX_SUBSTEPS: Final[int]
MAX_DELAY: Final[int]
MAX_NAME: Final[int]
MAX_PPR: Final[int]
BUILTIN: Final[tuple[str, ...]]
CONTROLLERS: Final[tuple[str, ...]]
CONTROLLER_CLASSES: Final[dict[str, type[Proposed] | type[RLTDE] | type[MLTDE] | type[PPPD]]]
SIGNALS: Final[list[str]]
TABLE3_WINDOW: Final[tuple[float, float]]
METRIC_NAMES: Final[list[str]]
SCENARIO_OPTIONS: Final[list[str]]
FRAME_LEN: Final[int]
PROTOCOL_VERSION: Final[int]
LOG_COLUMNS: Final[tuple[str, ...]]
# The real-time CLIs' option tables: (name, value placeholder, default, help), in --help's order.
LOOP_OPTIONS: Final[tuple[tuple[str, str, str, str], ...]]
TARGET_OPTIONS: Final[tuple[tuple[str, str, str, str], ...]]
LOOP_DEPRECATED: Final[tuple[tuple[str, str, str, str], ...]]
TARGET_DEPRECATED: Final[tuple[tuple[str, str, str, str], ...]]
WINDOW_RULE: Final[str]
STATUS_WATCHDOG: Final[int]
STATUS_TORQUE_LIMITED: Final[int]
STATUS_NO_COMMAND: Final[int]
STATUS_DROPPED: Final[int]
STATUS_ENDED: Final[int]

class TlsmcError(Exception):
    parameter: str | None
    joint: int | None
    value: float | None
    rule: str | None
    t: float | None
    record: Record | None

class ParameterError(TlsmcError, ValueError): ...
class InputError(TlsmcError, ValueError): ...
class NumericalError(TlsmcError, ArithmeticError): ...
class DivergedError(TlsmcError, ArithmeticError): ...
class ScenarioError(TlsmcError, ValueError): ...

class FrameError(TlsmcError, ValueError):
    reason: str

class StartupError(TlsmcError, TimeoutError): ...

@disjoint_base
class Controller:
    def step(
        self,
        t: float,
        theta: _Vector,
        theta_dot: _Vector,
        theta_d: _Vector,
        theta_d_dot: _Vector,
        theta_d_ddot: _Vector,
    ) -> _Array: ...
    def reset(self) -> None: ...
    def set_applied_torque(self, tau: _Vector) -> None: ...
    @property
    def s(self) -> _Array: ...
    @property
    def tde(self) -> _Array: ...
    @property
    def gains(self) -> dict[str, _Array]: ...
    @property
    def telemetry(self) -> dict[str, Any]: ...
    @property
    def gain_names(self) -> list[str]: ...
    @property
    def name(self) -> str: ...
    @property
    def joints(self) -> int: ...
    @property
    def ts(self) -> float: ...
    @property
    def tau_max(self) -> _Array: ...
    @property
    def params(self) -> dict[str, Any]: ...

@final
class Proposed(Controller):
    parameter_names: list[str]
    def __new__(
        cls,
        *,
        joints: int | None = None,
        m_bar: _PerJoint = ...,
        k0_bar: _PerJoint = ...,
        k1_bar: _PerJoint = ...,
        k2_bar: _PerJoint = ...,
        eta0: _PerJoint = ...,
        eta1: _PerJoint = ...,
        eta2: _PerJoint = ...,
        xi_s: _PerJoint = ...,
        xi_e: _PerJoint = ...,
        xi_0: _PerJoint = ...,
        p1: int = ...,
        q1: int = ...,
        p2: int = ...,
        q2: int = ...,
        ts: float = ...,
        tau_max: _PerJoint = ...,
        boundary_layer: _PerJoint | None = ...,
        k0_var_max: _PerJoint | None = ...,
        k1_var_max: _PerJoint | None = ...,
        k2_var_max: _PerJoint | None = ...,
    ) -> Proposed: ...

@final
class RLTDE(Controller):
    parameter_names: list[str]
    def __new__(
        cls,
        *,
        joints: int | None = None,
        m_bar: _PerJoint = ...,
        kc0: _PerJoint = ...,
        kc1: _PerJoint = ...,
        kc2_init: _PerJoint = ...,
        chi: float = ...,
        phi: _PerJoint = ...,
        alpha: _PerJoint = ...,
        ts: float = ...,
        tau_max: _PerJoint = ...,
        kc2_max: _PerJoint | None = ...,
    ) -> RLTDE: ...

@final
class MLTDE(Controller):
    parameter_names: list[str]
    def __new__(
        cls,
        *,
        joints: int | None = None,
        m_bar_min: _PerJoint = ...,
        k0: _PerJoint = ...,
        alpha: _PerJoint = ...,
        delta: _PerJoint = ...,
        ts: float = ...,
        tau_max: _PerJoint = ...,
        m_bar_max: _PerJoint | None = ...,
    ) -> MLTDE: ...

@final
class PPPD(Controller):
    parameter_names: list[str]
    def __new__(
        cls,
        *,
        joints: int | None = None,
        rho0: _PerJoint = ...,
        rho_inf: _PerJoint = ...,
        gamma: float = ...,
        kappa: float = ...,
        kv: _PerJoint = ...,
        kp: _PerJoint = ...,
        k_eps: _PerJoint = ...,
        ts: float = ...,
        tau_max: _PerJoint = ...,
    ) -> PPPD: ...

@final
class TwoLink:
    def __new__(
        cls,
        *,
        l1: float = ...,
        l2: float = ...,
        m1: float = ...,
        m2: float = ...,
        a1: float = ...,
        a2: float = ...,
        g: float = ...,
    ) -> TwoLink: ...
    @property
    def joints(self) -> int: ...
    @property
    def params(self) -> dict[str, float]: ...
    def acceleration(
        self, theta: _Vector, theta_dot: _Vector, tau: _Vector, tau_d: _Vector | None = None
    ) -> _Array: ...
    def step(
        self,
        theta: _Vector,
        theta_dot: _Vector,
        tau: _Vector,
        t: float,
        h: float,
        substeps: int = 1,
        disturbance: PulseTrain | None = None,
    ) -> tuple[_Array, _Array]: ...

@final
class JointOne:
    def __new__(cls, *, j: float = ..., b: float = ..., fc: float = ..., omega_c: float = ...) -> JointOne: ...
    @property
    def joints(self) -> int: ...
    @property
    def params(self) -> dict[str, float]: ...
    def acceleration(
        self, theta: _Vector, theta_dot: _Vector, tau: _Vector, tau_d: _Vector | None = None
    ) -> _Array: ...
    def step(
        self,
        theta: _Vector,
        theta_dot: _Vector,
        tau: _Vector,
        t: float,
        h: float,
        substeps: int = 1,
        disturbance: PulseTrain | None = None,
    ) -> tuple[_Array, _Array]: ...

@final
class Sinusoid:
    def __new__(
        cls,
        amplitude: _PerJoint,
        omega: _PerJoint,
        phase: _PerJoint | None = None,
        offset: _PerJoint | None = None,
        *,
        joints: int | None = None,
    ) -> Sinusoid: ...
    def at(self, t: float) -> tuple[_Array, _Array, _Array]: ...
    @property
    def joints(self) -> int: ...
    @property
    def amplitude(self) -> _Array: ...
    @property
    def omega(self) -> _Array: ...
    @property
    def phase(self) -> _Array: ...
    @property
    def offset(self) -> _Array: ...

@final
class PulseTrain:
    def __new__(cls, pulses: Sequence[tuple[int, float, float, float]] = ..., *, joints: int) -> PulseTrain: ...
    @staticmethod
    def poisson(
        *,
        joint: int,
        rate: float,
        amplitude: float,
        width: tuple[float, float],
        duration: float,
        seed: int = 0,
        joints: int,
    ) -> PulseTrain: ...
    def at(self, t: float) -> _Array: ...
    @property
    def pulses(self) -> list[tuple[int, float, float, float]]: ...
    @property
    def joints(self) -> int: ...
    def __len__(self) -> int: ...

@final
class Sensor:
    def __new__(
        cls, quantum: float | None = None, cutoff_hz: float = ..., *, ts: float = 1e-3, joints: int
    ) -> Sensor: ...
    def measure(self, theta: _Vector, theta_dot: _Vector) -> tuple[_Array, _Array]: ...
    def from_position(self, theta: _Vector) -> tuple[_Array, _Array]: ...
    def reset(self) -> None: ...
    @property
    def quantum(self) -> float | None: ...
    @property
    def cutoff_hz(self) -> float: ...
    @property
    def joints(self) -> int: ...

@final
class Arm:
    def __new__(
        cls,
        joints: Sequence[dict[str, Any]],
        *,
        tip: dict[str, Any] | None = None,
        gravity: Sequence[float] = ...,
        payload: dict[str, Any] | None = None,
        coulomb_velocity: float = 0.01,
    ) -> Arm: ...
    @staticmethod
    def from_urdf(
        path: str | os.PathLike[str],
        *,
        base: str | None = None,
        tip: str | None = None,
        locked: dict[str, float] | None = None,
        gravity: Sequence[float] = ...,
        payload: dict[str, Any] | None = None,
        coulomb_velocity: float = 0.01,
        armature: Sequence[float] | None = None,
    ) -> Arm: ...
    @property
    def joints(self) -> int: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def tau_max(self) -> _Array: ...
    @property
    def armature(self) -> _Array: ...
    @property
    def damping(self) -> _Array: ...
    @property
    def friction(self) -> _Array: ...
    def mass_matrix(self, theta: _Vector) -> _Array: ...
    def nonlinear_effects(self, theta: _Vector, theta_dot: _Vector) -> _Array: ...
    def gravity_torque(self, theta: _Vector) -> _Array: ...
    def nominal_inertia(self, theta: _Vector) -> _Array: ...
    def model_gains(self, theta: _Vector) -> dict[str, Any]: ...
    MODEL_RULES: ClassVar[list[tuple[str, str, str]]]
    PPPD_OMEGA: ClassVar[float]
    PPPD_OMEGA_EPS: ClassVar[float]
    @property
    def position_limits(self) -> tuple[_Array, _Array]: ...
    @property
    def velocity_limits(self) -> _Array: ...
    def inverse_dynamics(self, theta: _Vector, theta_dot: _Vector, theta_ddot: _Vector) -> _Array: ...
    def forward_dynamics(self, theta: _Vector, theta_dot: _Vector, tau: _Vector) -> _Array: ...
    def acceleration(
        self, theta: _Vector, theta_dot: _Vector, tau: _Vector, tau_d: _Vector | None = None
    ) -> _Array: ...
    def step(
        self,
        theta: _Vector,
        theta_dot: _Vector,
        tau: _Vector,
        t: float,
        h: float,
        substeps: int = 1,
        disturbance: PulseTrain | None = None,
    ) -> tuple[_Array, _Array]: ...

@final
class Record:
    @property
    def controller(self) -> str: ...
    @property
    def gain_names(self) -> list[str]: ...
    @property
    def joints(self) -> int: ...
    @property
    def signal_names(self) -> list[str]: ...
    def signal(self, name: str) -> _Array: ...
    def metrics(self, window: tuple[float, float] = ...) -> dict[str, Any]: ...
    def __len__(self) -> int: ...
    @staticmethod
    def from_signals(controller: Controller, signals: dict[str, _Array]) -> Record: ...

@final
class RawScenario:
    def __new__(
        cls,
        name: str,
        plant: TwoLink | JointOne | Arm,
        reference: Sinusoid,
        *,
        theta0: _PerJoint,
        theta_dot0: _PerJoint | None = None,
        disturbance: PulseTrain | None = None,
        ts: float = 1e-3,
        substeps: int = 5,
        duration: float,
        tau_max: _PerJoint,
        quantum: float | None = None,
        cutoff_hz: float = ...,
        proposed: Controller | None = None,
        rltde: Controller | None = None,
        mltde: Controller | None = None,
        pppd: Controller | None = None,
        start: dict[str, _PerJoint] | None = None,
    ) -> RawScenario: ...
    def run(self, controller: str, progress: Callable[[int, int], object] | None = None) -> Record: ...
    def controller(self, kind: str) -> Controller: ...
    def sensor(self) -> Sensor: ...
    @property
    def name(self) -> str: ...
    @property
    def joints(self) -> int: ...
    @property
    def plant(self) -> TwoLink | JointOne | Arm: ...
    @property
    def reference(self) -> Sinusoid: ...
    @property
    def start(self) -> dict[str, Any] | None: ...
    def reference_at(self, t: float) -> tuple[_Array, _Array, _Array]: ...
    @property
    def disturbance(self) -> PulseTrain: ...
    @property
    def ts(self) -> float: ...
    @property
    def substeps(self) -> int: ...
    @property
    def duration(self) -> float: ...
    @property
    def samples(self) -> int: ...
    @property
    def tau_max(self) -> _Array: ...
    @property
    def theta0(self) -> _Array: ...
    @property
    def theta_dot0(self) -> _Array: ...
    @property
    def quantum(self) -> float | None: ...
    @property
    def cutoff_hz(self) -> float: ...
    def variant(self, overrides: dict[str, Any]) -> RawScenario: ...
    @property
    def measurement_delay(self) -> int: ...
    @property
    def torque_delay(self) -> int: ...
    @property
    def noise_theta(self) -> float: ...
    @property
    def noise_theta_dot(self) -> float: ...
    @property
    def noise_seed(self) -> int: ...
    def to_json(
        self, *, plant_model: str | None = None, controllers: list[str] | None = None, source: str = ""
    ) -> str: ...
    @staticmethod
    def from_json(text: str, source: str = "<json>") -> tuple[RawScenario, dict[str, Any]]: ...
    def __eq__(self, value: object, /) -> bool: ...

def run_batch(
    runs: Any,
    *,
    workers: int | None = None,
    keep: str = "metrics",
    window: tuple[float, float] = ...,
    progress: Callable[[int, int], object] | None = None,
    first: int = 0,
) -> dict[str, Any]: ...
def records_bytes(runs: Any) -> float: ...
def search_space(controller: str) -> dict[str, tuple[float, float]]: ...
def simd_path() -> str: ...
def set_simd_path(path: str) -> None: ...
def builtin(name: str, *, duration: float | None = None, seed: int = 0) -> RawScenario: ...

# --- the wire codec (crates/tlsmc-wire, docs/protocol.md) ---------------------------------------

def encode_state(
    *,
    seq: int,
    theta: Sequence[float],
    theta_dot: Sequence[float],
    tau: Sequence[float],
    status: int = 0,
    ack: int = 0,
    ack_delay_us: int = 0,
    timestamp_us: int = 0,
    run: int = 0,
    boot: int = 0,
    applied: int = 0,
) -> bytes: ...
def encode_command(
    *,
    seq: int,
    tau: Sequence[float],
    watchdog_us: int = 0,
    ack: int = 0,
    ack_delay_us: int = 0,
    timestamp_us: int = 0,
    run: int = 1,
    end: bool = False,
    boot: int = 0,
) -> bytes: ...
def decode(data: bytes) -> Frame: ...
def reseal(data: bytes) -> bytes: ...
def crc32(data: bytes) -> int: ...

@final
class Frame:
    @property
    def kind(self) -> str: ...
    @property
    def seq(self) -> int: ...
    @property
    def ack(self) -> int: ...
    @property
    def ack_delay_us(self) -> int: ...
    @property
    def timestamp_us(self) -> int: ...
    @property
    def run(self) -> int: ...
    @property
    def boot(self) -> int: ...
    @property
    def applied(self) -> int | None: ...
    @property
    def joints(self) -> int: ...
    @property
    def theta(self) -> tuple[float, ...] | None: ...
    @property
    def theta_dot(self) -> tuple[float, ...] | None: ...
    @property
    def tau(self) -> tuple[float, ...]: ...
    @property
    def status(self) -> int | None: ...
    @property
    def watchdog_us(self) -> int | None: ...
    @property
    def end(self) -> bool | None: ...
    def to_bytes(self) -> bytes: ...
    def __eq__(self, value: object, /) -> bool: ...
    __hash__: None  # type: ignore[assignment]

@final
class StreamDecoder:
    def __new__(cls) -> StreamDecoder: ...
    def feed(self, data: bytes) -> list[Frame | FrameError]: ...
    @property
    def skipped_bytes(self) -> int: ...
    @property
    def buffered(self) -> int: ...
    def clear(self) -> None: ...

@final
class FrameKey:
    def __new__(cls, path: str) -> FrameKey: ...
    def seal(self, frame: bytes) -> bytes: ...
    def open(self, data: bytes) -> bytes | str: ...
    def open_stream(self, data: bytes) -> list[bytes | str]: ...
    @property
    def skipped_bytes(self) -> int: ...

# --- real time (crates/tlsmc-rt) --------------------------------------------------------------

@final
class Target:
    def __new__(
        cls,
        *,
        udp: str | None = None,
        peer: str | None = None,
        serial: str | None = None,
        baud_rate: int = ...,
        duration: float | None = None,
        watchdog_periods: int = ...,
        ramp_ms: float = ...,
        spin_us: int = ...,
        cmd_spin_us: int = ...,
        realtime: bool = ...,
        priority: int = ...,
        key: str | None = None,
        scenario_json: str | None = None,
    ) -> Target: ...
    def run(self) -> dict[str, Any]: ...
    def stop(self) -> None: ...
    @property
    def report(self) -> dict[str, Any] | None: ...
    @property
    def link(self) -> str: ...
    @property
    def pty_path(self) -> str | None: ...
    @property
    def scenario(self) -> str | None: ...
    @property
    def joints(self) -> int: ...

def make_realtime(priority: int = 80, who: str = "tlsmc") -> dict[str, Any]: ...
def check_priority(priority: int) -> None: ...
def rt_mode(rt: str | None, no_rt: bool = False) -> tuple[str, list[str]]: ...
def window_bounds(start: float, end: float, duration: float, loop_run: bool = False) -> tuple[float, float]: ...
def check_baud(baud_rate: int, name: str = ...) -> None: ...

@final
class LoopState:
    def __new__(
        cls,
        *,
        scenario: Any | None = None,
        controller: str = ...,
        duration: float | None = None,
        phase_us: int = ...,
        spin_us: int = ...,
        stale_periods: int = ...,
        watchdog_us: int = ...,
        startup_timeout: float = ...,
        window: tuple[float, float] = ...,
        params: Sequence[str] | None = None,
        link: str = "",
    ) -> LoopState: ...
    @property
    def run_id(self) -> int: ...
    @property
    def joints(self) -> int: ...
    @property
    def columns(self) -> list[str]: ...
    @property
    def started(self) -> bool: ...
    @property
    def complete(self) -> bool: ...
    @property
    def deadline(self) -> int: ...
    @property
    def steps_expected(self) -> int: ...
    @property
    def spin_ns(self) -> int: ...
    @property
    def duration(self) -> float: ...
    @property
    def window_warning(self) -> str | None: ...
    @property
    def gain_names(self) -> list[str]: ...
    def discard(self, n: int = 1) -> None: ...
    def begin_startup(self, now: int) -> int: ...
    def check_startup(self, now: int) -> None: ...
    def on_sample(
        self,
        index: int,
        at: int,
        theta: Sequence[float],
        theta_dot: Sequence[float] | None = None,
        tau: Sequence[float] | None = None,
        *,
        lost: int = 0,
        seq: int | None = None,
        status: int = 0,
        ours: bool = True,
        rtt_us: float = ...,
    ) -> bool: ...
    def torque(self) -> list[float]: ...
    def on_torque_sent(self, ok: bool) -> None: ...
    def stop_by_link(self, rule: str, what: str) -> None: ...
    def on_zero_torque(self, ok: bool) -> None: ...
    def on_datagram(self, data: bytes, at: int, from_peer: bool = True) -> bool: ...
    def on_stream(self, data: bytes, at: int) -> int: ...
    def on_refused(self, reason: str) -> None: ...
    def link_skipped_bytes(self, n: int) -> None: ...
    def on_io_error(self, err: OSError) -> None: ...
    def on_deadline(self, wake: int) -> bytes | None: ...
    def on_sent(self, ok: bool, now: int) -> None: ...
    def after_cycle(self, now: int) -> str | None: ...
    def stop_by_signal(self) -> None: ...
    def zero_command(self, now: int) -> bytes: ...
    def on_zero_sent(self, ok: bool) -> None: ...
    def report(self, role: str = "bridge") -> dict[str, Any]: ...
    def rows_from(self, start: int) -> list[list[float]]: ...
    def log(self) -> NDArray[np.float64]: ...

@final
class LogChannels:
    def __new__(cls, gains: list[str], joints: int) -> LogChannels: ...
    @property
    def topics(self) -> list[str]: ...
    def schema(self, k: int) -> tuple[str, str]: ...
    def encode(self, row: Sequence[float]) -> list[bytes]: ...

def run_loop(
    *,
    udp: str | None = None,
    bind: str = ...,
    serial: str | None = None,
    baud_rate: int = ...,
    scenario: Any | None = None,
    controller: str = ...,
    duration: float | None = None,
    phase_us: int = ...,
    spin_us: int = ...,
    stale_periods: int = ...,
    watchdog_us: int = ...,
    startup_timeout: float = ...,
    window: tuple[float, float] = ...,
    params: Sequence[str] | None = None,
    realtime: bool = ...,
    priority: int = ...,
    key: str | None = None,
) -> tuple[dict[str, Any], NDArray[np.float64]]: ...
def write_loop_mcap(
    path: str | os.PathLike[str], log: NDArray[np.float64], controller: str, params: str = "{}"
) -> None: ...
def log_columns(joints: int) -> list[str]: ...
def cli_help(which: str) -> str: ...

# --- what a torque-controlled arm demands (crates/tlsmc-py/src/limits.rs) ---------------------------

@final
class Stop:
    @property
    def rule(self) -> str: ...
    @property
    def joint(self) -> int | None: ...
    @property
    def limit(self) -> float: ...
    @property
    def value(self) -> float: ...
    @property
    def predicted(self) -> float: ...
    @property
    def t(self) -> float: ...
    @property
    def message(self) -> str: ...
    def to_dict(self) -> dict[str, Any]: ...

@final
class Limits:
    STOP_RULES: ClassVar[list[str]]
    def __new__(
        cls,
        tau_max: _PerJoint,
        rate_max: _PerJoint,
        lower: _PerJoint,
        upper: _PerJoint,
        velocity: _PerJoint,
        *,
        ts: float = 1e-3,
        horizon: float = 2e-3,
        decel: float = ...,
        min_success_rate: float = ...,
    ) -> Limits: ...
    @property
    def joints(self) -> int: ...
    def apply(self, t: float, tau: _Vector, last: _Vector) -> tuple[list[float], int]: ...
    def check(self, t: float, q: _Vector, dq: _Vector) -> Stop | None: ...
    def check_success_rate(self, t: float, rate: float) -> Stop | None: ...
    @property
    def torque_clips(self) -> list[int]: ...
    @property
    def rate_clips(self) -> list[int]: ...
    @property
    def tau_max(self) -> list[float]: ...
    @property
    def step_max(self) -> list[float]: ...
    @property
    def position_limits(self) -> tuple[list[float], list[float]]: ...
    @property
    def velocity_limits(self) -> list[float]: ...
    @property
    def horizon(self) -> float: ...
    @property
    def decel(self) -> float: ...
    @property
    def min_success_rate(self) -> float: ...

@final
class LinkWatchdog:
    def __new__(cls, fd: int, timeout: float) -> LinkWatchdog: ...
    def feed(self) -> None: ...
    def disarm(self) -> None: ...
    @property
    def fired(self) -> bool: ...
    @property
    def timeout(self) -> float: ...
    def close(self) -> None: ...
