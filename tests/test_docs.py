"""The README stays true to the code: its command table names every option of every command, its
layer drawing is the architecture test's, and the result tables live in docs/results.md."""

from __future__ import annotations

import re
from pathlib import Path

from mubot.cli.main import build_parser
from tests.test_architecture import LAYERS

README = Path(__file__).resolve().parents[1] / "README.md"
RESULTS = README.parent / "docs" / "results.md"


def _commands():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return sub.choices


def test_readme_command_table_lists_every_option():
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## Commands"):]
    section = section[: section.index("\n## ", 4)]
    rows = {m.group(1): m.group(0) for m in re.finditer(r"^\| `mubot (\w+)[^|]*\|.*$", section, re.M)}
    missing = []
    for name, sub in _commands().items():
        assert name in rows, f"no README row for mubot {name}"
        for action in sub._actions:
            for opt in action.option_strings:
                if opt.startswith("--") and opt != "--help" and f"`{opt}" not in rows[name]:
                    missing.append(f"mubot {name} {opt}")
    assert missing == []


def _drawn_layers(text: str) -> dict[str, set[str]]:
    """The README's layer drawing (the block after ``<!-- layers -->``) as room → rooms it imports."""
    block = text[text.index("<!-- layers -->"):].split("```")[1]
    drawn: dict[str, set[str]] = {}
    for line in block.strip().splitlines():
        rooms, targets = (part.strip() for part in line.split("─▶"))
        allowed = set() if targets == "base only" else {t.strip() for t in targets.split(",")}
        for room in rooms.split(","):
            drawn[room.strip()] = allowed
    return drawn


def test_readme_layer_drawing_is_the_architecture_tests_layers():
    drawn = _drawn_layers(README.read_text(encoding="utf-8"))
    rooms = {room: allowed for room, allowed in LAYERS.items() if room not in ("base", "top", "__main__")}
    assert drawn == rooms


def test_results_live_in_docs_results_and_the_readme_fits_a_screen():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    results = RESULTS.read_text(encoding="utf-8")
    # each table of figures is in docs/results.md, with the command that produced it
    for heading in ("## The thesis's trials, faithful", "## Time step and convergence", "## Performance"):
        assert heading in results
    assert "python benchmarks/run.py perf" in results
