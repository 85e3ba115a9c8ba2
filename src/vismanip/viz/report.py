"""A static HTML report (``index.html``) of a campaign: its tables, plots, videos and results files.

The page is one self-contained file beside its media: no script, no style sheet or font from the
network, so it opens from a laptop's disk, a shared drive or a CI artefact alike. Every file it
shows is copied into the report's folder (unless it is there already) and referred to by a
relative path. Videos are the package's H.264 MP4s (``yuv420p``), which browsers play.
"""

from __future__ import annotations

import html
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

__all__ = ["ReportTable", "write_html_report"]

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px; padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 1.6em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #f2f2f2; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.fail td { background: #fff3f3; } figure { margin: 1em 0; } img, video { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #555; } .meta { color: #555; font-size: 0.85em; }
"""


@dataclass(frozen=True)
class ReportTable:
    """A table of the report: a title, the column names and the rows (cells as text or numbers).

    ``failed_rows``: indices of rows drawn as failures (a trial that failed).
    """

    title: str
    columns: Sequence[str]
    rows: Sequence[Sequence[object]]
    caption: str = ""
    failed_rows: frozenset[int] = field(default_factory=frozenset)

    def __post_init__(self) -> None:
        for i, row in enumerate(self.rows):
            if len(row) != len(self.columns):
                raise ValueError(f"ReportTable {self.title!r}: row {i} has {len(row)} cells, expected {len(self.columns)} "
                                 f"(the columns {list(self.columns)})")


def _cell(value: object) -> str:
    if isinstance(value, bool):
        return f"<td>{'yes' if value else 'no'}</td>"
    if isinstance(value, (int, float)):
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        return f'<td class="num">{html.escape(text)}</td>'
    return f"<td>{html.escape('' if value is None else str(value))}</td>"


def _table_html(t: ReportTable) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in t.columns)
    fail = ' class="fail"'
    body = "\n".join(f"<tr{fail if i in t.failed_rows else ''}>" + "".join(_cell(v) for v in row) + "</tr>"
                     for i, row in enumerate(t.rows))
    caption = f"<p class=\"meta\">{html.escape(t.caption)}</p>" if t.caption else ""
    return f"<h2>{html.escape(t.title)}</h2>\n<table>\n<tr>{head}</tr>\n{body}\n</table>\n{caption}"


def _bring(folder: Path, path: str | Path) -> str:
    """``path`` copied into ``folder`` (if it is not there already); its name relative to it."""
    src = Path(path)
    if not src.is_file():
        raise ValueError(f"report: {str(src)!r} is not a file")
    dst = folder / src.name
    if src.resolve() != dst.resolve():
        shutil.copyfile(src, dst)
    return src.name


def write_html_report(
    folder: str | Path,
    title: str,
    *,
    intro: str = "",
    meta: dict[str, object] | None = None,
    tables: Sequence[ReportTable] = (),
    images: Sequence[tuple[str | Path, str]] = (),
    videos: Sequence[tuple[str | Path, str]] = (),
    files: Sequence[tuple[str | Path, str]] = (),
) -> Path:
    """Write ``folder/index.html``: a heading, ``meta`` (command, commit, seed...), the ``tables``,
    the ``images`` and ``videos`` (each ``(path, caption)``) and links to ``files`` (``(path,
    label)``: the JSON results). Media and files are copied into ``folder``.

    Returns the page's path. Raises ValueError naming a media file that does not exist.
    """
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{html.escape(title)}</title>",
             f"<style>{_STYLE}</style>\n</head>\n<body>", f"<h1>{html.escape(title)}</h1>"]
    if intro:
        parts.append(f"<p>{html.escape(intro)}</p>")
    if meta:
        parts.append("<p class=\"meta\">" + "<br>\n".join(f"<b>{html.escape(str(k))}</b>: {html.escape(str(v))}"
                                                          for k, v in meta.items()) + "</p>")
    parts += [_table_html(t) for t in tables]
    if videos:
        parts.append("<h2>Videos</h2>")
        for path, caption in videos:
            name = html.escape(_bring(out, path))
            parts.append(f"<figure><video src=\"{name}\" controls muted playsinline preload=\"auto\"></video>"
                         f"<figcaption>{html.escape(caption)} (<a href=\"{name}\">{name}</a>)</figcaption></figure>")
    if images:
        parts.append("<h2>Plots</h2>")
        for path, caption in images:
            name = html.escape(_bring(out, path))
            parts.append(f"<figure><img src=\"{name}\" alt=\"{html.escape(caption)}\"><figcaption>{html.escape(caption)}"
                         "</figcaption></figure>")
    if files:
        parts.append("<h2>Results files</h2>\n<ul>")
        parts += [f"<li><a href=\"{html.escape(_bring(out, path))}\">{html.escape(label)}</a></li>" for path, label in files]
        parts.append("</ul>")
    parts.append("</body>\n</html>\n")
    page = out / "index.html"
    page.write_text("\n".join(parts), encoding="utf-8")
    return page
