"""The Markdown the reports write, as HTML: the subset report.md and REPRODUCTION.md use.

`to_html` turns headings, paragraphs, GitHub tables, ``-`` lists, ``>`` quotes, code
spans, ``**bold**``, ``_italic_``/``*italic*``, links and images into HTML, with every
piece of text escaped (a robot or file name is text, never markup). The only raw HTML
kept is the section anchor ``<a id="NAME"></a>`` REPRODUCTION.md writes before each
heading. Images are handed to ``image`` (their path → a ``data:`` URI, or None to show
the alternative text), so the page needs no other file.
"""

from __future__ import annotations

import html
import re
from collections.abc import Callable

__all__ = ["inline", "to_html"]

_ANCHOR = re.compile(r'^<a id="([A-Za-z0-9_.:-]+)"></a>$')
_HEADING = re.compile(r"^(#{1,6})\s+(.*)$")
_IMAGE = re.compile(r"^!\[([^\]]*)\]\(([^)\s]+)\)$")
_TOKEN = re.compile(
    r"`(?P<code>[^`]+)`"
    r"|!\[(?P<ialt>[^\]]*)\]\((?P<isrc>[^)\s]+)\)"
    r"|\[(?P<text>[^\]]+)\]\((?P<href>[^)\s]+)\)"
    r"|\*\*(?P<bold>.+?)\*\*"
    r"|(?<![\w*])\*(?P<em1>[^*\s][^*]*?)\*(?![\w*])"
    r"|(?<![\w])_(?P<em2>[^_\s][^_]*?)_(?![\w])"
)
_SAFE_HREF = re.compile(r"^(#|https?://|[A-Za-z0-9_./-]+$)")

Image = Callable[[str], str | None]


def _esc(text: str) -> str:
    return html.escape(text, quote=True)


def _href(url: str) -> str:
    """A link target: in-page anchors and plain relative or web addresses, else ``#``."""
    return _esc(url) if _SAFE_HREF.match(url) and not url.lower().startswith("javascript") else "#"


def inline(text: str, image: Image | None = None) -> str:
    """One line of Markdown as escaped HTML (code, images, links, bold, italic)."""
    out: list[str] = []
    pos = 0
    for m in _TOKEN.finditer(text):
        out.append(_esc(text[pos : m.start()].replace("\\|", "|")))
        pos = m.end()
        if m["code"] is not None:
            out.append(f"<code>{_esc(m['code'])}</code>")
        elif m["isrc"] is not None:
            out.append(_img(m["ialt"], m["isrc"], image))
        elif m["href"] is not None:
            out.append(f'<a href="{_href(m["href"])}">{inline(m["text"], image)}</a>')
        elif m["bold"] is not None:
            out.append(f"<strong>{inline(m['bold'], image)}</strong>")
        else:
            out.append(f"<em>{inline(m['em1'] or m['em2'], image)}</em>")
    out.append(_esc(text[pos:].replace("\\|", "|")))
    return "".join(out)


def _img(alt: str, src: str, image: Image | None) -> str:
    uri = image(src) if image else None
    if uri is None:
        return f'<span class="missing-figure">[figure {_esc(alt or src)} not embedded]</span>'
    return f'<img alt="{_esc(alt)}" src="{_esc(uri)}">'


def _cells(line: str) -> list[str]:
    body = line.strip()
    body = body[1:] if body.startswith("|") else body
    body = body[:-1] if body.endswith("|") and not body.endswith("\\|") else body
    return [c.strip() for c in re.split(r"(?<!\\)\|", body)]


def _is_rule(line: str) -> bool:
    return bool(re.fullmatch(r"\s*\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?\s*", line))


def _table(lines: list[str], image: Image | None) -> str:
    head = _cells(lines[0])
    out = ['<div class="table-wrap"><table class="md"><thead><tr>']
    out += [f"<th>{inline(c, image)}</th>" for c in head]
    out.append("</tr></thead><tbody>")
    for line in lines[2:]:
        out.append("<tr>" + "".join(f"<td>{inline(c, image)}</td>" for c in _cells(line)) + "</tr>")
    out.append("</tbody></table></div>")
    return "".join(out)


def to_html(text: str, image: Image | None = None) -> str:
    """Markdown (the reports' subset, module docstring) as an HTML fragment."""
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    para: list[str] = []

    def flush() -> None:
        if para:
            out.append("<p>" + " ".join(inline(p, image) for p in para) + "</p>")
            para.clear()

    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if not stripped:
            flush()
            i += 1
            continue
        if m := _ANCHOR.match(stripped):
            flush()
            out.append(f'<a id="{_esc(m[1])}"></a>')
            i += 1
            continue
        if m := _HEADING.match(stripped):
            flush()
            level = len(m[1])
            out.append(f"<h{level}>{inline(m[2], image)}</h{level}>")
            i += 1
            continue
        if stripped.startswith("|") and i + 1 < len(lines) and _is_rule(lines[i + 1]):
            flush()
            j = i + 2
            while j < len(lines) and lines[j].strip().startswith("|"):
                j += 1
            out.append(_table(lines[i:j], image))
            i = j
            continue
        if m := _IMAGE.match(stripped):
            flush()
            out.append(f"<figure>{_img(m[1], m[2], image)}</figure>")
            i += 1
            continue
        if stripped.startswith(">"):
            flush()
            j = i
            quote: list[str] = []
            while j < len(lines) and lines[j].strip().startswith(">"):
                quote.append(lines[j].strip()[1:].lstrip())
                j += 1
            out.append(f"<blockquote>{to_html(chr(10).join(quote), image)}</blockquote>")
            i = j
            continue
        if re.match(r"^[-*] ", stripped):
            flush()
            items: list[str] = []
            j = i
            while j < len(lines) and lines[j].strip():
                s = lines[j].strip()
                if re.match(r"^[-*] ", s):
                    items.append(s[2:])
                elif items:  # a continuation line of the item
                    items[-1] += " " + s
                else:
                    break
                j += 1
            out.append("<ul>" + "".join(f"<li>{inline(t, image)}</li>" for t in items) + "</ul>")
            i = j
            continue
        para.append(stripped)
        i += 1
    flush()
    return "\n".join(out)
