"""An MJCF file's ``<include file=…>`` files are bounded as the main file is (issue 22, item 9's rest): a
regular file, at most ``MAX_MODEL_BYTES``, ``<replicate>`` counts multiplied through the include,
and at most ``MAX_INCLUDES`` includes in all; checked before MuJoCo reads anything."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
from test_hostile_inputs import _within

from tlsmc._tlsmc import ParameterError

pytest.importorskip("mujoco")

from tlsmc.mujoco_plant import MAX_INCLUDES, MAX_MODEL_BYTES, MujocoPlant

ARM = '<mujoco><body><joint name="j1" type="hinge"/><geom size="0.1" mass="1"/></body></mujoco>'


def main_including(d: Path, name: str, around: str = "") -> Path:
    """main.xml whose worldbody includes `name` (inside `<replicate count=around>` if given)."""
    inc = f'<include file="{name}"/>'
    if around:
        inc = f'<replicate count="{around}" offset="0 0 0.01">{inc}</replicate>'
    p = d / "main.xml"
    p.write_text(f"<mujoco><worldbody>{inc}</worldbody></mujoco>")
    return p


def test_a_model_with_nested_includes_still_loads(tmp_path):
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "arm.xml").write_text('<mujoco><include file="link.xml"/></mujoco>')
    (tmp_path / "parts" / "link.xml").write_text(ARM)
    p = MujocoPlant(main_including(tmp_path, "parts/arm.xml"))
    assert p.joint_names == ("j1",)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_an_included_fifo_is_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "arm.xml")
    e = _within(5, lambda: MujocoPlant(main_including(tmp_path, "arm.xml")))
    assert isinstance(e, ParameterError), repr(e)
    assert "included file" in str(e), str(e)
    assert "must be a regular file" in str(e), str(e)


def test_an_included_folder_or_huge_file_is_refused_before_it_is_read(tmp_path):
    (tmp_path / "dir.xml").mkdir()
    with pytest.raises(ParameterError, match=r"included file .*dir\.xml: is not a regular file"):
        MujocoPlant(main_including(tmp_path, "dir.xml"))
    big = tmp_path / "big.xml"
    with big.open("wb") as f:
        f.truncate(MAX_MODEL_BYTES + 1)  # sparse: nothing written, nothing read
    t = time.monotonic()
    with pytest.raises(ParameterError, match=rf"included file .*big\.xml: is {MAX_MODEL_BYTES + 1} bytes"):
        MujocoPlant(main_including(tmp_path, "big.xml"))
    assert time.monotonic() - t < 1.0


def test_replicate_counts_multiply_through_an_include(tmp_path):
    # 100 copies of a file that makes 1000 copies: 10⁵ bodies, past the 10⁴ bound.
    (tmp_path / "many.xml").write_text(
        '<mujoco><replicate count="1000" offset="0 0 0.01"><geom size="0.01"/></replicate></mujoco>'
    )
    t = time.monotonic()
    with pytest.raises(ParameterError, match=r"included file .*many\.xml: <replicate count='1000'> makes 100000"):
        MujocoPlant(main_including(tmp_path, "many.xml", around="100"))
    assert time.monotonic() - t < 1.0


def test_an_include_cycle_is_refused_by_the_bound(tmp_path):
    (tmp_path / "a.xml").write_text('<mujoco><include file="b.xml"/></mujoco>')
    (tmp_path / "b.xml").write_text('<mujoco><include file="a.xml"/></mujoco>')
    with pytest.raises(ParameterError, match=rf"includes more than {MAX_INCLUDES} files in all"):
        MujocoPlant(main_including(tmp_path, "a.xml"))
