"""The batch's SIMD lanes on both instruction sets (tlsmc._tlsmc.simd_path): the baseline build's
and AVX2, chosen at run time. Every run gives the same numbers bit for bit on both, and in a pack
the same as alone."""

from __future__ import annotations

import numpy as np
import pytest

import tlsmc
from tlsmc import ParameterError, _tlsmc


@pytest.fixture
def restore_auto():
    yield
    _tlsmc.set_simd_path("auto")


def _batch() -> dict[str, np.ndarray]:
    # Nine 2-DOF runs: two packs of four and one alone, plant variants of sim1 cut to 0.3 s.
    s = tlsmc.Scenario(tlsmc.sim1().raw.variant({"loop.duration": 0.3}))
    runs = [(s, c, {"plant.scale.mass": 0.8 + 0.05 * i}) for i, c in enumerate(["PPPD", "Proposed", "RLTDE"] * 3)]
    rows = tlsmc.run_batch(runs, window=(0.0, 0.3), progress=False)
    return {k: np.asarray(rows[k]) for k in ("ma_deg", "rms_deg", "tau_rms", "chattering")}


def test_both_paths_give_the_same_bits(restore_auto):
    paths = ["scalar", "avx2"] if _tlsmc.simd_path() == "avx2" else ["scalar"]
    got = {}
    for path in paths:
        _tlsmc.set_simd_path(path)
        assert _tlsmc.simd_path() == path
        got[path] = _batch()
    for path in paths:
        for name, v in got[path].items():
            assert v.tobytes() == got["scalar"][name].tobytes(), (path, name)
    # A lone run (one lane, no pack) gives the same bits as its row in the batch.
    s = tlsmc.Scenario(tlsmc.sim1().raw.variant({"loop.duration": 0.3}))
    lone = tlsmc.run_batch([(s, "Proposed", {"plant.scale.mass": 0.8 + 0.05 * 1})], window=(0.0, 0.3), progress=False)
    assert np.asarray(lone["rms_deg"])[0].tobytes() == got["scalar"]["rms_deg"][1].tobytes()


def test_a_bad_path_is_refused_by_name(restore_auto):
    with pytest.raises(ParameterError, match='`path` = "sse9"'):
        _tlsmc.set_simd_path("sse9")
    _tlsmc.set_simd_path("auto")
    assert _tlsmc.simd_path() in ("scalar", "avx2")
