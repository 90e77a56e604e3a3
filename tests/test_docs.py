"""The numbers in the docs come from the code: the generated blocks are current."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import docs_tables  # noqa: E402


def test_engine_doc_tables_are_current() -> None:
    text = docs_tables.DOC.read_text()
    assert docs_tables.render(text) == text, "run: python scripts/docs_tables.py --write"


def test_readme_opens_with_the_two_setup_commands() -> None:
    head = (ROOT / "README.md").read_text().split("\n")[:8]
    assert any(line.startswith("make demo") for line in head)
    assert any(line.startswith("make test") for line in head)
