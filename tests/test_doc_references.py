"""The specification a user reads is docs/model.md: no reference points to the developers' specification
file, which users do not have, and every "docs/model.md §n" names a section that exists."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SEARCHED = ["kickocp", "docs", "tests", "scripts", "configs"]
SUFFIXES = {".py", ".md", ".toml", ".txt"}
WORD = "SP" + "EC"  # spelled apart so that this file is not a hit of `grep -r` for it itself


def texts():
    files = [ROOT / "README.md", ROOT / "BENCHMARKS.md"]
    for folder in SEARCHED:
        files += [p for p in sorted((ROOT / folder).rglob("*")) if p.suffix in SUFFIXES and p.is_file()]
    for path in files:
        if path.exists() and path != Path(__file__).resolve():
            yield path.relative_to(ROOT), path.read_text(errors="replace")


def sections() -> set[str]:
    model = (ROOT / "docs" / "model.md").read_text()
    return set(re.findall(r"^## ([0-9]+)\. ", model, re.M))


def test_model_md_keeps_the_numbering_the_references_use():
    assert sections() == {str(n) for n in range(1, 8)}


def test_no_reference_to_a_spec_file_and_every_model_section_exists():
    known = sections()
    stale, dangling = [], []
    for path, text in texts():
        for number, line in enumerate(text.splitlines(), 1):
            if re.search(rf"\b{WORD}\b", line):
                stale.append(f"{path}:{number}: {line.strip()[:100]}")
            for n in re.findall(r"docs/model\.md §([0-9]+)", line):
                if n not in known:
                    dangling.append(f"{path}:{number}: docs/model.md §{n}")
    assert not stale, (f"'{WORD}' references a file users do not have; write 'docs/model.md §n' (the same numbering; "
                       "§7, the athlete kicks, is docs/athlete.md):\n" + "\n".join(stale))
    assert not dangling, "no such section in docs/model.md:\n" + "\n".join(dangling)
