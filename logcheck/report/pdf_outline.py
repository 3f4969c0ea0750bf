"""Bookmarks (the PDF outline) for the reports' PDFs, appended as an incremental update.

matplotlib's ``PdfPages`` writes pages but no outline.  :func:`add_outline`
appends to the finished file, as the PDF standard allows (ISO 32000-1, 7.5.6,
incremental updates): the outline items, an ``/Outlines`` root, a new
revision of the document catalog that points to it (and opens the outline
panel), a cross-reference section for these objects and a trailer whose
``/Prev`` points at the original one.  Nothing already written is changed, so
a reader that ignores the update sees the same document.

Titles are written as UTF-16BE hex strings, so any heading text (including
text taken from a log) is data: no delimiter in it can end the string.
Checked by reading the outline back with pypdf (``tests/test_report_pdf_outline.py``).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Sequence

__all__ = ["add_outline"]

#: Most bookmarks written (a report has a few dozen headings).
MAX_ITEMS = 500
_TITLE_CHARS = 200


def _hex_text(text: str) -> bytes:
    t = " ".join(str(text).split())[:_TITLE_CHARS]
    return b"<FEFF" + t.encode("utf-16-be").hex().upper().encode("ascii") + b">"


def _trailer_info(data: bytes) -> tuple[int, int, int, bytes | None]:
    """``(size, root, startxref, info)`` of the last trailer of a classic-xref PDF."""
    m = list(re.finditer(rb"trailer\s*<<(.*?)>>\s*startxref\s*(\d+)\s*%%EOF", data, re.S))
    if not m:
        raise ValueError("no classic trailer (not a file written by matplotlib?)")
    body, startxref = m[-1].group(1), int(m[-1].group(2))
    size = re.search(rb"/Size\s+(\d+)", body)
    root = re.search(rb"/Root\s+(\d+)\s+0\s+R", body)
    info = re.search(rb"/Info\s+(\d+\s+0\s+R)", body)
    if not size or not root:
        raise ValueError("trailer without /Size or /Root")
    return int(size.group(1)), int(root.group(1)), startxref, info.group(1) if info else None


def _object_body(data: bytes, num: int) -> bytes:
    m = re.search(rb"(?<![0-9])%d\s+0\s+obj\s*<<(.*?)>>\s*endobj" % num, data, re.S)
    if not m:
        raise ValueError(f"object {num} not found")
    return m.group(1)


def _page_refs(data: bytes, catalog: bytes) -> list[int]:
    pages = re.search(rb"/Pages\s+(\d+)\s+0\s+R", catalog)
    if not pages:
        raise ValueError("catalog without /Pages")
    kids = re.search(rb"/Kids\s*\[(.*?)\]", _object_body(data, int(pages.group(1))), re.S)
    if not kids:
        raise ValueError("page tree without /Kids")
    return [int(n) for n in re.findall(rb"(\d+)\s+0\s+R", kids.group(1))]


def add_outline(path, entries: Sequence[tuple[int, str, int]]) -> int:
    """Append bookmarks ``(level, title, page number from 1)`` to the PDF at ``path``; return how many.

    Levels nest (a level-3 entry after a level-2 one is its child); an entry's
    page is clamped to the document.  Does nothing for an empty list.
    """
    items = [(int(lv), str(t), int(p)) for lv, t, p in list(entries)[:MAX_ITEMS]]
    if not items:
        return 0
    path = Path(path)
    data = path.read_bytes()
    size, root, startxref, info = _trailer_info(data)
    catalog = _object_body(data, root)
    pages = _page_refs(data, catalog)
    if not pages:
        return 0

    # Tree: each item's parent is the nearest earlier item of a lower level (else the root).
    base = size  # new object numbers: base = outline root, base + 1 + i = item i, then the catalog keeps `root`
    parent = [base] * len(items)
    stack: list[int] = []
    for i, (lv, _, _) in enumerate(items):
        while stack and items[stack[-1]][0] >= lv:
            stack.pop()
        parent[i] = base + 1 + stack[-1] if stack else base
        stack.append(i)
    children: dict[int, list[int]] = {}
    for i, par in enumerate(parent):
        children.setdefault(par, []).append(i)

    def num(i: int) -> int:
        return base + 1 + i

    objs: dict[int, bytes] = {}
    for i, (lv, title, page) in enumerate(items):
        sib = children[parent[i]]
        k = sib.index(i)
        page_obj = pages[min(max(page, 1), len(pages)) - 1]
        d = [b"/Title " + _hex_text(title), b"/Parent %d 0 R" % parent[i],
             b"/Dest [%d 0 R /XYZ null null null]" % page_obj]
        if k > 0:
            d.append(b"/Prev %d 0 R" % num(sib[k - 1]))
        if k + 1 < len(sib):
            d.append(b"/Next %d 0 R" % num(sib[k + 1]))
        kids = children.get(num(i), [])
        if kids:
            d += [b"/First %d 0 R" % num(kids[0]), b"/Last %d 0 R" % num(kids[-1]), b"/Count %d" % -len(kids)]
        objs[num(i)] = b"<< " + b" ".join(d) + b" >>"
    top = children[base]
    objs[base] = b"<< /Type /Outlines /First %d 0 R /Last %d 0 R /Count %d >>" % (num(top[0]), num(top[-1]), len(items))
    cat = re.sub(rb"/(Outlines|PageMode)\s+(\d+\s+0\s+R|/\w+)", b"", catalog).strip()
    objs[root] = b"<< " + cat + b" /Outlines %d 0 R /PageMode /UseOutlines >>" % base

    out = bytearray(data if data.endswith(b"\n") else data + b"\n")
    offsets: dict[int, int] = {}
    for n in sorted(objs):
        offsets[n] = len(out)
        out += b"%d 0 obj\n" % n + objs[n] + b"\nendobj\n"
    xref = len(out)
    out += b"xref\n"
    nums = sorted(offsets)
    runs: list[list[int]] = []
    for n in nums:  # consecutive numbers share a subsection
        if runs and n == runs[-1][-1] + 1:
            runs[-1].append(n)
        else:
            runs.append([n])
    for run in runs:
        out += b"%d %d\n" % (run[0], len(run))
        for n in run:
            out += b"%010d 00000 n \n" % offsets[n]
    new_size = max(size, base + 1 + len(items))
    trailer = b"/Size %d /Root %d 0 R /Prev %d" % (new_size, root, startxref)
    if info:
        trailer += b" /Info " + info
    out += b"trailer\n<< " + trailer + b" >>\nstartxref\n%d\n%%%%EOF\n" % xref
    path.write_bytes(bytes(out))
    return len(items)
