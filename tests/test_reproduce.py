"""`tlsmc reproduce` (tlsmc.reproduce): Table 3, table3.json, the figures and index.html."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tomllib
from html.parser import HTMLParser
from pathlib import Path

import pytest

import tlsmc
from tlsmc.index_page import FORMATS, format_value
from tlsmc.reproduce import (
    BOUNDARY_LAYER_PHI,
    FIGURES,
    PAPER_TABLE3,
    _figures,
    format_table,
    table3_document,
)

PNG = b"\x89PNG\r\n\x1a\n"
REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    proc = subprocess.run(
        [sys.executable, "-m", "tlsmc.cli", "reproduce", "--out", str(out), "--long-run-seconds", "20"],
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return out, proc


def test_prints_table_3_beside_the_paper_within_100_columns(reproduced):
    _, proc = reproduced
    text = proc.stdout
    for run in ("sim1", "sim2", "experiment"):
        assert re.search(rf"^{run} ", text, re.M), run
    for by_ctrl in PAPER_TABLE3.values():
        for v in by_ctrl.values():
            for x in v["ma_deg"] + v["rms_deg"]:
                assert f"{x:.4f} (" in text, x
    # Table 3 on Table 2 gains, then on the equal-effort gains (tlsmc/tuned/).
    assert text.count("ranking as the paper's in") == 6
    assert "Equal tuning effort" in text
    out, _ = reproduced
    widest = max((line for line in text.splitlines() if str(out) not in line), key=len)  # paths aside
    assert len(widest) <= 100, widest


def test_shows_progress_per_stage(reproduced):
    _, proc = reproduced
    err = proc.stderr
    for stage in ("[1/5] sim1", "[2/5] sim2", "[3/5] experiment", "[4/5] long-run: 20 s", "[5/5] figures"):
        assert f"tlsmc reproduce {stage}" in err, stage
    assert err.count(": done (") == 5


def test_table3_json_carries_ours_the_papers_window_and_units(reproduced):
    out, _ = reproduced
    doc = json.loads((out / "table3.json").read_text())
    assert doc["window_s"] == [5.0, 8.0]
    assert doc["units"] == {"ma_deg": "degree", "rms_deg": "degree", "window_s": "second"}
    assert set(doc["runs"]) == {"sim1", "sim2", "experiment"}
    for run, joints in (("sim1", 2), ("sim2", 2), ("experiment", 1)):
        entry = doc["runs"][run]
        assert entry["joints"] == joints
        assert set(entry["controllers"]) == set(tlsmc.CONTROLLERS)
        for c, v in entry["controllers"].items():
            assert v["paper"] == PAPER_TABLE3[run][c]
            assert set(v["ours"]) == {"ma_deg", "rms_deg"}, (run, c)
            assert len(v["ours"]["ma_deg"]) == len(v["ours"]["rms_deg"]) == joints
            assert all(x >= 0 for x in v["ours"]["ma_deg"] + v["ours"]["rms_deg"])
    m = tlsmc.builtin("sim1").run("Proposed").metrics()
    assert doc["runs"]["sim1"]["controllers"]["Proposed"]["ours"]["ma_deg"] == [float(x) for x in m.ma_deg]


def test_table3_document_marks_a_failed_run():
    doc = table3_document({"sim1": {"PPPD": {"error": "diverged"}}})
    assert doc["runs"]["sim1"]["controllers"]["PPPD"]["ours"] == {"error": "diverged"}
    assert doc["runs"]["sim2"]["controllers"]["RLTDE"]["ours"] == {"error": "not run"}


def test_writes_every_figure_as_png_and_svg(reproduced):
    out, _ = reproduced
    assert [name for name, _ in FIGURES] == [f.name for f in _figures()]
    assert FORMATS == ("png", "svg")
    for name, _ in FIGURES:
        png = (out / f"{name}.png").read_bytes()
        assert png[:8] == PNG, name
        assert len(png) > 10_000, name
        svg = (out / f"{name}.svg").read_text(encoding="utf-8")
        assert svg.startswith("<?xml"), name
        assert "<svg" in svg, name


class _Links(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.targets: set[str] = set()
        self.captions: list[str] = []
        self._in_caption = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for key, value in attrs:
            if key in ("href", "src") and value:
                self.targets.add(value)
        self._in_caption = tag == "figcaption"
        if self._in_caption:
            self.captions.append("")

    def handle_endtag(self, tag: str) -> None:
        if tag == "figcaption":
            self._in_caption = False

    def handle_data(self, data: str) -> None:
        if self._in_caption:
            self.captions[-1] += data


def test_index_shows_table_3_and_lists_every_file(reproduced):
    out, _ = reproduced
    page = (out / "index.html").read_text(encoding="utf-8")
    links = _Links()
    links.feed(page)
    files = {p.name for p in out.iterdir()} - {"index.html"}
    assert links.targets == files
    assert len(links.captions) == len(FIGURES)
    for (name, paper), caption in zip(FIGURES, links.captions, strict=True):
        assert caption.startswith(f"{paper}:" if paper else "Not in the paper:"), (name, caption)
        assert len(caption) > 40, name
    for run in PAPER_TABLE3:
        assert f"<h3>{run}</h3>" in page
    assert "0.0268 (1)" in page  # a paper value beside ours


def test_format_table_fits_100_columns_with_failures_and_large_values():
    ours = {
        run: {
            c: {"ma_deg": [1234.5678] * len(v["ma_deg"]), "rms_deg": [5e-324] * len(v["ma_deg"])} for c, v in by.items()
        }
        for run, by in PAPER_TABLE3.items()
    }
    ours["sim2"]["PPPD"] = {"error": "diverged"}
    text = format_table(ours)
    assert max(len(line) for line in text.splitlines()) <= 100
    assert "failed" in text
    assert "5e-324" not in text
    assert "1234.5678" in text


def test_tiny_values_print_as_zero():
    assert format_value(5e-324) == "0"
    assert format_value(-1e-9) == "0"
    assert format_value(0.0) == "0"
    assert format_value(0.00005) == "0.0001"
    assert format_value(0.0268) == "0.0268"


def test_boundary_layer_is_the_shipped_scenarios():
    path = REPO / "scenarios" / "experiment-boundary-layer.toml"
    if not path.exists():
        pytest.skip("not run from a source tree")
    doc = tomllib.loads(path.read_text(encoding="utf-8"))
    assert doc["controller"]["proposed"]["boundary_layer"] == [BOUNDARY_LAYER_PHI]
