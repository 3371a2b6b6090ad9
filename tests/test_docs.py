"""The documentation stays true to the code: every checker code is documented and every
documented code exists, the examples in docs/formats.md are documents the readers accept,
and README and docs link only to files inside the repository."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from regrasp import check, io

ROOT = Path(__file__).resolve().parents[1]
FORMATS = ROOT / "docs" / "formats.md"
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _section(text: str, heading: str) -> str:
    """The text of a `## heading` section, up to the next `## ` heading."""
    start = text.index(f"## {heading}")
    end = text.find("\n## ", start + 1)
    return text[start:] if end < 0 else text[start:end]


def _table_codes(section: str) -> list[str]:
    """The codes in the first column of a section's tables (rows like "| `code` | ... |")."""
    return re.findall(r"^\| `([a-z_]+)` \|", section, flags=re.M)


def _json_block(section: str) -> dict:
    """The first ```json block of a section, parsed."""
    match = re.search(r"```json\n(.*?)\n```", section, flags=re.S)
    assert match, "no JSON example in the section"
    return json.loads(match.group(1))


def test_the_checker_table_lists_exactly_the_violation_codes() -> None:
    section = _section(FORMATS.read_text(), "What a checker holds a plan to")
    codes = _table_codes(section)
    documented = [c for c in codes if c not in check.INFO_CODES]
    assert sorted(documented) == sorted(check.VIOLATION_CODES), \
        "docs/formats.md's checker table and check.VIOLATION_CODES differ"
    assert len(documented) == len(set(documented)), "a code is documented twice"


def test_every_info_code_is_documented() -> None:
    section = _section(FORMATS.read_text(), "What a checker holds a plan to")
    assert sorted(c for c in _table_codes(section) if c in check.INFO_CODES) == sorted(check.INFO_CODES)


def test_the_scene_example_is_a_valid_scene() -> None:
    doc = _json_block(_section(FORMATS.read_text(), "Scene: `regrasp.scene/1`"))
    spec = io.parse_scene(doc)
    assert spec.object.start[2, 3] == pytest.approx(spec.table.top_height, abs=io.REST_HEIGHT_TOL_M)


def test_the_query_example_is_a_valid_query() -> None:
    doc = _json_block(_section(FORMATS.read_text(), "Query: `regrasp.query/1`"))
    spec = io.parse_query(doc)
    assert spec.constraint is not None and spec.constraint.type == "slide"


def test_every_format_the_library_reads_or_writes_has_a_section() -> None:
    text = FORMATS.read_text()
    for tag in (io.SCENE_FORMAT, io.PLAN_FORMAT, io.QUERY_FORMAT, io.PATH_FORMAT, "regrasp.run/1"):
        assert re.search(rf"^## .*`{re.escape(tag)}`", text, flags=re.M), f"no section for {tag}"
    for field in ("object.observation", "time_from_start"):
        assert field in text


@pytest.mark.parametrize("doc", DOCS, ids=[p.name for p in DOCS])
def test_links_stay_inside_the_repository_and_resolve(doc: Path) -> None:
    text = doc.read_text()
    assert "../shared" not in text, f"{doc.name} points at a folder outside the repository"
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
        if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
            continue
        assert (doc.parent / target).exists(), f"{doc.name} links to {target}, which does not exist"


def test_readme_tables_are_whole() -> None:
    """A blank line or an unescaped `|` inside a Markdown table breaks it in two or shifts its cells."""
    lines = (ROOT / "README.md").read_text().splitlines()
    for i, line in enumerate(lines):
        if not line.startswith("|"):
            continue
        cells = re.split(r"(?<!\\)\|", line.strip())[1:-1]
        header = next(lines[j] for j in range(i, -1, -1) if lines[j].startswith("|") and
                      (j == 0 or not lines[j - 1].startswith("|")))
        assert len(cells) == len(re.split(r"(?<!\\)\|", header.strip())[1:-1]), f"README line {i + 1}: {line}"
        if i + 2 < len(lines) and lines[i + 1] == "" and lines[i + 2].startswith("|"):
            pytest.fail(f"README line {i + 2}: a blank line splits a table")


def _module_cells(text: str, heading: str) -> list[str]:
    """The backquoted names in the first column of a section's table (`regrasp.x`, `a/b.py`)."""
    rows = re.findall(r"^\| ([^|]+) \|", _section(text, heading), flags=re.M)
    return [name for row in rows for name in re.findall(r"`([^`]+)`", row)]


def test_the_readme_module_table_names_modules_that_exist() -> None:
    import importlib.util  # noqa: PLC0415

    names = _module_cells((ROOT / "README.md").read_text(), "What is here")
    assert "regrasp.perception" in names and "regrasp.foliation" in names
    for name in names:
        assert importlib.util.find_spec(name) is not None, f"README names {name}, which is not a module"


def test_the_architecture_map_names_files_that_exist() -> None:
    text = (ROOT / "docs" / "architecture.md").read_text()
    section = _section(text, "Where to look")
    paths = re.findall(r"`([a-z_/]+(?:\.py|\.hpp|/))`", section)
    assert "perception/camera.py" in paths and "planning/" in paths
    for path in paths:
        base = ROOT if path.startswith(("benchmarks/", "tests/", "docs/")) else ROOT / "src" / "regrasp"
        assert (base / path).exists(), f"docs/architecture.md names {path}, which does not exist"
