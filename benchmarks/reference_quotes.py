"""Regenerate the README's and docs' quotes of ``benchmarks/references.json``
(``python benchmarks/references.py --quotes``): every figure marked ``<!-- ref ROBOT WHERE KEY -->``
(``WHERE`` a task, or ``TASK/SPACE`` for one space's entry) is rewritten from the file with the
decimals it was printed with, every ``N %<!-- share X ROBOT WHERE KEY -->`` as 100·X over that
figure, and docs/results.md's reference table is :func:`references.markdown`'s.
``tests/test_references.py`` checks the result independently."""

from __future__ import annotations

import re
from pathlib import Path

NUMBER = r"(−|-)?(\d[\d,]*(?:\.\d+)?)"
REF = re.compile(NUMBER + r"(\s*(?:m/s|V|Hz|rad|W)?\**\s*<!-- ref (\S+) (\S+) (\S+) -->)")
SHARE = re.compile(NUMBER + r"(\s*%\**\s*<!-- share (\S+) (\S+) (\S+) (\S+) -->)")
#: the first line of docs/results.md's reference table (the table runs to the first line not a row)
TABLE_HEAD = "| robot, task | parameter space | speed m/s (at dt/4) | reward | gait |"


def value(refs: dict, robot: str, where: str, key: str) -> float:
    """The file's figure ``key`` of ``robot``'s ``where`` (a task, or ``TASK/SPACE``)."""
    task, _, space = where.partition("/")
    e = refs[robot][task]
    return float((e["spaces"][space] if space else e)[key])


def _printed(sign: str | None, digits: str, x: float) -> str:
    """``x`` printed as ``sign digits`` was: the same decimals, thousands commas if it had them."""
    decimals = len(digits.partition(".")[2])
    text = f"{abs(x):{',' if ',' in digits else ''}.{decimals}f}"
    return (("−" if sign in (None, "−") else "-") if x < 0 else "") + text


def requote(text: str, refs: dict) -> str:
    """``text`` with every marked quote set to the file's figure."""
    text = REF.sub(lambda m: _printed(m[1], m[2], value(refs, *m.groups()[3:])) + m[3], text)
    return SHARE.sub(lambda m: _printed(m[1], m[2], 100.0 * float(m[4]) / value(refs, *m.groups()[4:])) + m[3], text)


def retable(text: str, table: str) -> str:
    """``text`` with the reference table (from its ``TABLE_HEAD`` line to the end of the rows)
    replaced by ``table``; unchanged where it has none."""
    lines = text.split("\n")
    if TABLE_HEAD not in lines:
        return text
    i = lines.index(TABLE_HEAD)
    j = i
    while j < len(lines) and lines[j].startswith("|"):
        j += 1
    return "\n".join([*lines[:i], *table.split("\n"), *lines[j:]])


def regenerate(paths: list[Path], refs: dict, table: str) -> list[Path]:
    """Rewrite ``paths`` (markdown files) from ``refs``; the files that changed."""
    changed = []
    for path in paths:
        old = path.read_text(encoding="utf-8")
        new = retable(requote(old, refs), table)
        if new != old:
            path.write_text(new, encoding="utf-8")
            changed.append(path)
    return changed
