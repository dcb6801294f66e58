"""One name and one definition for each thing (issue 10): the controller list, the built-ins and
the substep maximum come from the core, and the bindings' errors keep what the OS said."""

import errno
import socket

import pytest

import tlsmc
from tlsmc import ParameterError, ScenarioError, _tlsmc
from tlsmc.scenario_file.rules import MAX_SUBSTEPS


def test_the_controller_names_and_classes_are_the_cores_one_list() -> None:
    assert tlsmc.CONTROLLERS == _tlsmc.CONTROLLERS == ("RLTDE", "PPPD", "MLTDE", "Proposed")
    assert tuple(_tlsmc.CONTROLLER_CLASSES) == tlsmc.CONTROLLERS
    for name, cls in _tlsmc.CONTROLLER_CLASSES.items():
        assert cls is getattr(_tlsmc, name)
        assert cls(joints=1).name == name
    with pytest.raises(ParameterError, match="must be one of RLTDE, PPPD, MLTDE, Proposed"):
        tlsmc.sim1().raw.run("LQR")


def test_the_builtins_are_defined_once_by_the_core() -> None:
    assert tlsmc.BUILTIN[: len(_tlsmc.BUILTIN)] == _tlsmc.BUILTIN
    for name in ("sim1", "sim2", "experiment"):
        raw = _tlsmc.builtin(name)
        assert isinstance(raw, _tlsmc.RawScenario)
        assert raw.name == name == tlsmc.builtin(name).name
    assert _tlsmc.builtin("long-run", duration=2.0, seed=3).duration == 2.0
    with pytest.raises(ParameterError, match="must be one of sim1, sim2, experiment, long-run, long-run-bounded"):
        _tlsmc.builtin("sim3")
    with pytest.raises(ParameterError, match="apply only to long-run"):
        _tlsmc.builtin("sim1", seed=1)
    assert not hasattr(_tlsmc, "sim1")


def test_the_substep_maximum_is_the_cores_everywhere() -> None:
    assert MAX_SUBSTEPS == _tlsmc.MAX_SUBSTEPS == 1000
    raw = _tlsmc.builtin("sim1")
    with pytest.raises(ParameterError, match=f"must be in 1..={MAX_SUBSTEPS}"):
        raw.plant.step([0.0, 0.0], [0.0, 0.0], [0.0, 0.0], 0.0, 1e-3, MAX_SUBSTEPS + 1)
    doc = tlsmc.sim1().to_dict()
    doc["loop"]["substeps"] = MAX_SUBSTEPS + 1
    with pytest.raises(ScenarioError, match=rf"`loop.substeps` = 1001: must be an integer in 1..={MAX_SUBSTEPS}"):
        tlsmc.Scenario.from_dict(doc)
    doc["loop"]["substeps"] = MAX_SUBSTEPS
    assert tlsmc.Scenario.from_dict(doc).raw.substeps == MAX_SUBSTEPS


def test_the_readers_name_and_delay_caps_are_the_bindings() -> None:
    from tlsmc.scenario_file import rules as scenario_file

    assert scenario_file.MAX_NAME == _tlsmc.MAX_NAME == 200
    assert scenario_file.MAX_DELAY == _tlsmc.MAX_DELAY == 64
    doc = tlsmc.experiment().to_dict()
    doc["sensor"]["delay"] = _tlsmc.MAX_DELAY + 1
    with pytest.raises(ScenarioError, match=rf"`sensor.delay` = 65: must be an integer in 0..={_tlsmc.MAX_DELAY}"):
        tlsmc.Scenario.from_dict(doc)
    doc["sensor"]["delay"] = _tlsmc.MAX_DELAY
    assert tlsmc.Scenario.from_dict(doc).raw.measurement_delay == _tlsmc.MAX_DELAY
    with pytest.raises(ParameterError, match="at most 200 characters"):
        _tlsmc.RawScenario(
            "x" * 201, _tlsmc.JointOne(), _tlsmc.Sinusoid(0.1, 1.0, joints=1), theta0=0.0, duration=1.0, tau_max=1.0
        )


def test_a_target_that_cannot_bind_raises_oserror_with_the_errno() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        with pytest.raises(OSError, match=f"cannot bind UDP 127.0.0.1:{port}") as e:
            _tlsmc.Target(udp=f"127.0.0.1:{port}", peer="127.0.0.1:9", realtime=False)
    assert e.value.errno == errno.EADDRINUSE


def test_every_exception_class_is_a_tlsmc_error_and_its_builtin() -> None:
    bases = {
        "ParameterError": ValueError,
        "InputError": ValueError,
        "NumericalError": ArithmeticError,
        "DivergedError": ArithmeticError,
        "ScenarioError": ValueError,
        "FrameError": ValueError,
        "StartupError": TimeoutError,
    }
    for name, builtin in bases.items():
        cls = getattr(_tlsmc, name)
        assert cls.__bases__ == (_tlsmc.TlsmcError, builtin), name
        assert cls.__module__ == "tlsmc._tlsmc"
        assert cls.__doc__
    assert _tlsmc.TlsmcError.__bases__ == (Exception,)
    assert _tlsmc.TlsmcError.record is None
