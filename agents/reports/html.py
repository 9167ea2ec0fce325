"""The one HTML writer of the reports: page skeleton, tables, figures, lists, escaping.

Every piece of text that comes from data goes through :func:`escape`; tables come from
DataFrames (:func:`table`, numbers by :func:`number`); figures are ``<figure>`` elements
with a caption (:func:`image`).
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

__all__ = ["STYLE", "bullets", "escape", "image", "number", "page", "table", "write_page"]

STYLE = (
    "body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
    "table.t{border-collapse:collapse;font-size:90%}"
    "table.t td,table.t th{border:1px solid #ccc;padding:2px 6px}"
    "figure{display:inline-block;margin:6px;vertical-align:top}img{max-width:520px}"
    "figure.wide{display:block}figure.wide img{max-width:100%}"
)


def escape(text: object) -> str:
    """``text`` as HTML text (``&``, ``<``, ``>`` and quotes escaped)."""
    return html.escape(str(text))


def number(v: float) -> str:
    """Four significant digits, without an exponent for ordinary magnitudes."""
    if v != 0 and not 1e-3 <= abs(v) < 1e7:
        return f"{v:.4g}"
    return f"{v:,.0f}" if abs(v) >= 1e4 else f"{v:.4g}"


def table(df: Any) -> str:
    """A DataFrame as an HTML table (no index, cells escaped, floats by :func:`number`)."""
    return df.to_html(index=False, border=0, classes="t", float_format=number, escape=True)


def image(src: str, caption: str, *, wide: bool = False) -> str:
    """A figure: the image at ``src`` (relative to the page) above its caption."""
    cls = ' class="wide"' if wide else ""
    return (
        f'<figure{cls}><img src="{escape(src)}" alt="{escape(caption)}">'
        f"<figcaption>{escape(caption)}</figcaption></figure>"
    )


def bullets(items: Mapping[str, object]) -> str:
    """A list of ``key: value`` items."""
    rows = "".join(f"<li>{escape(k)}: {escape(v)}</li>" for k, v in items.items())
    return f"<ul>{rows}</ul>"


def page(title: str, body: Iterable[str]) -> str:
    """A whole HTML page: ``title`` in the head, the ``body`` parts (HTML) in order."""
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>{escape(title)}</title>"
        f"<style>{STYLE}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )


def write_page(path: str | Path, title: str, body: Iterable[str]) -> Path:
    """Write :func:`page` to ``path`` (its folder made if missing); returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page(title, body), encoding="utf-8")
    return path
