"""tlsmc: the two-level gain-learning nonlinear sliding mode controller of robot manipulators.

The controllers, plants and simulation live in Rust (``tlsmc._tlsmc``); this package adds
scenarios and scenario files, run results, figures and the ``tlsmc`` command.

>>> import tlsmc
>>> result = tlsmc.sim1().run("Proposed")
>>> result.metrics().ma_deg.shape
(2,)
"""

from tlsmc._tlsmc import (
    MAX_JOINTS,
    MLTDE,
    PPPD,
    RLTDE,
    Arm,
    Controller,
    DivergedError,
    InputError,
    JointOne,
    NumericalError,
    ParameterError,
    Proposed,
    PulseTrain,
    Record,
    ScenarioError,
    Sensor,
    Sinusoid,
    TlsmcError,
    TwoLink,
    __version__,
    search_space,
)
from tlsmc.result import Metrics, Result
from tlsmc.scenarios import BUILTIN, CONTROLLERS, Scenario, builtin, experiment, load, long_run, sim1, sim2
from tlsmc.study.batch import BatchResult, run_batch


def __getattr__(name: str) -> object:
    # MuJoCo is an optional extra: `tlsmc.MujocoPlant` imports it only when first used.
    if name == "MujocoPlant":
        from tlsmc.mujoco_plant import MujocoPlant

        return MujocoPlant
    raise AttributeError(f"module 'tlsmc' has no attribute {name!r}")


__all__ = [
    "BUILTIN",
    "CONTROLLERS",
    "MAX_JOINTS",
    "MLTDE",
    "PPPD",
    "RLTDE",
    "Arm",
    "BatchResult",
    "Controller",
    "DivergedError",
    "InputError",
    "JointOne",
    "Metrics",
    "MujocoPlant",
    "NumericalError",
    "ParameterError",
    "Proposed",
    "PulseTrain",
    "Record",
    "Result",
    "Scenario",
    "ScenarioError",
    "Sensor",
    "Sinusoid",
    "TlsmcError",
    "TwoLink",
    "__version__",
    "builtin",
    "experiment",
    "load",
    "long_run",
    "run_batch",
    "search_space",
    "sim1",
    "sim2",
]
