"""How results are shown: the tables' number format and the ``index.html`` page of a results
folder, shared by ``tlsmc reproduce`` and ``tlsmc run``."""

from __future__ import annotations

import html
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

from tlsmc._tlsmc import __version__

__all__ = ["FORMATS", "format_value", "write_index"]

#: How a number is printed in the tables: four decimals as in the paper; below half the last
#: digit it is 0 (not 5e-324 or 0.0000).
_TINY = 0.5e-4


def format_value(x: float) -> str:
    """A table value: four decimals, as the paper prints them; ``"0"`` below half the last digit."""
    return "0" if abs(x) < _TINY else f"{x:.4f}"


#: The formats every figure is saved in (the page shows the PNG, linked to the others).
FORMATS: tuple[str, ...] = ("png", "svg")

_STYLE = """body { font-family: sans-serif; max-width: 1200px; margin: 2em auto; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0; font-variant-numeric: tabular-nums; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
figure { margin: 2em 0; } img { max-width: 100%; border: 1px solid #eee; }
figcaption { margin-top: 0.4em; } .fail { color: #a00; }"""


def write_index(
    folder: str | os.PathLike[str],
    *,
    title: str,
    intro: str,
    tables: str,
    figures: Sequence[tuple[str, str]],
    files: Sequence[tuple[str, str]] = (),
    failures: Mapping[str, Mapping[str, str]] | None = None,
) -> Path:
    """Writes ``folder/index.html``: a title, an introduction, the tables (HTML), every figure
    (``(png file, caption)``; linked to its SVG twin when there is one) and the other files with a
    line each. Returns its path. Used by ``tlsmc reproduce`` and ``tlsmc run``."""
    folder = Path(folder)
    body = [f"<h1>{html.escape(title)}</h1>", f"<p>{html.escape(intro)}</p>"]
    for run, fails in (failures or {}).items():
        for what, msg in fails.items():
            body.append(f'<p class="fail">FAILED {html.escape(run)}/{html.escape(what)}: {html.escape(msg)}</p>')
    body += ["<h2>Tracking errors</h2>", tables, "<h2>Figures</h2>"]
    listed = []
    for png, caption in figures:
        vector = [Path(png).with_suffix(f".{f}").name for f in FORMATS if f != "png"]
        vector = [v for v in vector if (folder / v).exists()]
        links = " ".join(f'<a href="{html.escape(v)}">{html.escape(Path(v).suffix[1:].upper())}</a>' for v in vector)
        body.append(
            f'<figure id="{html.escape(Path(png).stem)}"><a href="{html.escape(png)}">'
            f'<img src="{html.escape(png)}" alt="{html.escape(caption)}"></a>'
            f"<figcaption>{html.escape(caption)} {links}</figcaption></figure>"
        )
        listed += [png, *vector]
    body.append("<h2>Files</h2><ul>")
    for name, what in files:
        body.append(f'<li><a href="{html.escape(name)}">{html.escape(name)}</a>: {html.escape(what)}</li>')
    body.append(
        "<li>" + ", ".join(f'<a href="{html.escape(n)}">{html.escape(n)}</a>' for n in listed) + ": the figures</li>"
    )
    body.append("</ul>")
    body.append(f"<p><small>Written {time.strftime('%Y-%m-%d %H:%M:%S')} by tlsmc {__version__}.</small></p>")
    page = (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n<style>\n{_STYLE}\n</style>\n</head>\n<body>\n"
        + "\n".join(body)
        + "\n</body>\n</html>\n"
    )
    path = folder / "index.html"
    path.write_text(page, encoding="utf-8")
    return path
