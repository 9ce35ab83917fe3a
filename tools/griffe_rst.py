"""A Griffe extension for ``make docs``: sphsim's docstrings are written in reStructuredText
(Sphinx roles, double-backquoted literals, simple tables); mkdocstrings renders Markdown.
This turns the few constructs they use into their Markdown equivalents before rendering:

- ``:func:`~a.b.c``` → `` `c` ``, ``:class:`a.b.C``` → `` `a.b.C` `` (any role);
- ````literal```` → `` `literal` ``;
- a paragraph ending in ``::`` (an RST literal block follows) → ``:``;
- simple tables (columns framed by ``====  ====`` lines) → Markdown tables;
- in a numpydoc ``Parameters`` section, a line ``name : what it is`` whose right side is a
  description rather than a type (the compact style of several classes here) becomes
  ``name :`` with the description below it, so that it renders as the description.

Only the rendered text changes; the source docstrings stay as they are.
"""
from __future__ import annotations

import re

from griffe import Extension

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|data|attr|obj|exc|const):`(~?)([^`]+)`")
_LITERAL = re.compile(r"``([^`]+)``")
_BORDER = re.compile(r"^=+(?: +=+)+ *$")


def _role(m: re.Match) -> str:
    target = m.group(2)
    return f"`{target.rsplit('.', 1)[-1]}`" if m.group(1) else f"`{target}`"


def _columns(border: str) -> list[tuple[int, int]]:
    return [(m.start(), m.end()) for m in re.finditer(r"=+", border)]


def _cells(line: str, cols: list[tuple[int, int]]) -> list[str]:
    out = []
    for i, (start, _) in enumerate(cols):
        end = cols[i + 1][0] if i + 1 < len(cols) else len(line)
        out.append(line[start:end].strip())
    return out


def _tables(text: str) -> str:
    lines = text.split("\n")
    out, i = [], 0
    while i < len(lines):
        if not _BORDER.match(lines[i]):
            out.append(lines[i])
            i += 1
            continue
        cols = _columns(lines[i])
        j = i + 1
        rows = []
        borders = 1
        while j < len(lines) and borders < 3:
            if _BORDER.match(lines[j]):
                borders += 1
                if borders == 2:
                    rows.append(None)   # the header ends here
            elif lines[j].strip():
                rows.append(_cells(lines[j], cols))
            j += 1
        if borders < 3 or None not in rows:   # not a table we know: leave it
            out.append(lines[i])
            i += 1
            continue
        head_end = rows.index(None)
        head, body = rows[:head_end], rows[head_end + 1:]
        header = [" ".join(c[k] for c in head).strip() for k in range(len(cols))]
        md = ["| " + " | ".join(header) + " |", "|" + "---|" * len(cols)]
        md += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in body]
        out += [""] + md + [""]
        i = j
    return "\n".join(out)


_TYPE = re.compile(r"^[A-Za-z_][\w.]*( of [\w ]+)?(, optional)?$")
_ITEM = re.compile(r"^([A-Za-z_][\w, ]*) : (.+)$")


def _parameters(text: str) -> str:
    lines = text.split("\n")
    out, section = [], None
    for i, line in enumerate(lines):
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if re.match(r"^-{3,}$", nxt) and line.strip():
            section = line.strip()
        m = _ITEM.match(line)
        if section == "Parameters" and m and not _TYPE.match(m.group(2).strip()):
            out += [f"{m.group(1)} :", "    " + m.group(2)]
        else:
            out.append(line)
    return "\n".join(out)


def to_markdown(text: str) -> str:
    text = _parameters(_tables(text))
    text = _ROLE.sub(_role, text)
    text = _LITERAL.sub(r"`\1`", text)
    return re.sub(r"::$", ":", text, flags=re.M)


class RstToMarkdown(Extension):
    """Rewrite every docstring of the loaded package as Markdown (see the module)."""

    def on_instance(self, *, obj, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = to_markdown(obj.docstring.value)
