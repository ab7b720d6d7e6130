"""Griffe extension for the docs build: reads islandkit's docstrings as Markdown-flavoured numpydoc.

islandkit's docstrings use Sphinx roles (:class:`Island`), reST literals (``x``, ``::`` blocks)
and numpydoc sections whose entries are ``name : what it is`` on one line. This extension
rewrites them for mkdocstrings when the docs are built; the source is not changed:

- a role becomes inline code (`Island`), a double-backtick literal single-backtick code;
- a paragraph ending in ``::`` ends in ``:`` (the indented block after it stays a code block);
- in Parameters, Attributes, Returns, Yields and Raises sections, an entry ``name : text`` whose
  text is a phrase rather than a type (see ``_is_description``) is read as a name and its
  description, not a name and a type.
"""
from __future__ import annotations

import re

import griffe

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|data|mod|attr|exc|obj|const|func):`~?\.?([^`]+)`")
_LITERAL = re.compile(r"``([^`]+?)``")
_ENTRY = re.compile(r"^(?P<name>\*{0,2}[A-Za-z_][\w.]*(?:, *\*{0,2}[A-Za-z_][\w.]*)*) : (?P<text>.+)$")
_SECTIONS = {"parameters", "other parameters", "attributes", "returns", "yields", "raises", "receives"}


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _is_description(text: str, line: str, following: str) -> bool:
    """Whether the text after ``name :`` describes the name rather than giving its type.

    A standard numpydoc entry (``config : IslandConfig, optional`` with its description indented on
    the lines below) keeps its type; one word is a type too. Anything else (a phrase, a ``;``, a
    long text) is islandkit's one-line ``name : what it is``."""
    text = text.strip()
    if " " not in text:
        return False
    described_below = following.strip() != "" and _indent(following) > _indent(line)
    return not (described_below and ";" not in text and len(text) <= 60)


def markdownify(text: str) -> str:
    """``text`` (a docstring) with roles, literals and one-line numpydoc entries rewritten."""
    text = _ROLE.sub(lambda m: f"`{m.group(1)}`", text)
    text = _LITERAL.sub(lambda m: f"`{m.group(1)}`", text)
    lines = text.split("\n")
    out: list[str] = []
    section = None
    for i, line in enumerate(lines):
        following = lines[i + 1].strip() if i + 1 < len(lines) else ""
        if line.strip() and re.fullmatch(r"-{3,}", following):
            section = line.strip().lower()
            out.append(line)
            continue
        if line.rstrip().endswith("::") and not line.strip().startswith(("-", "*")) or line.rstrip().endswith(" ::"):
            line = line.rstrip()[:-1]
        match = _ENTRY.match(line) if section in _SECTIONS else None
        if match and _is_description(match["text"], line, lines[i + 1] if i + 1 < len(lines) else ""):
            out.append(match["name"])
            out.append("    " + match["text"])
            continue
        out.append(line)
    return "\n".join(out)


class IslandkitDocstrings(griffe.Extension):
    """Rewrite every docstring of the loaded objects once, when the object is made."""

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:  # griffe calls it for every object
        if not obj.is_alias and obj.docstring is not None:
            obj.docstring.value = markdownify(obj.docstring.value)
