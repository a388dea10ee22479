"""docs/language.md is the language reference the code cites: it must exist, be cited by
that name, have the sections cited, and name every diagnostic code and node type."""

from __future__ import annotations

import re
import subprocess
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "language.md"
NODES_DOC = ROOT / "docs" / "nodes.md"

#: The old name of the reference, spelt so that this file does not cite it itself.
OLD_NAME = "LANGUAGE" + ".md"

#: A citation: ``docs/language.md §5``, ``docs/language.md §5, §7``,
#: ``docs/language.md §3 (built-in variables) and §4 (node types…)``.
CITATION = re.compile(r"docs/language\.md((?:(?:\s*,\s*|\s+and\s+|\s+)§\d+(?:\s*\([^)]*\))?)+)")
SECTION_HEADING = re.compile(r"^## (\d+)\. \S", re.M)
CODE = r"[EW]_[A-Z][A-Z_]*[A-Z]"


@cache
def repo_files() -> tuple[Path, ...]:
    """Files of the repository: tracked ones and new ones not ignored (not node_modules)."""
    try:
        out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                             cwd=ROOT, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    rels = {r for r in out.decode("utf-8", "surrogateescape").split("\0") if r}
    return tuple(ROOT / r for r in sorted(rels)
                 if "node_modules" not in Path(r).parts and (ROOT / r).is_file())


def text_of(path: Path) -> str | None:
    data = path.read_bytes()
    if b"\0" in data[:8192]:
        return None
    return data.decode("utf-8", "replace")


@cache
def doc() -> str:
    return DOC.read_text(encoding="utf-8")


def sections(text: str) -> dict[int, str]:
    """Numbered ``## N. Title`` sections of the doc: number → text up to the next one."""
    marks = list(SECTION_HEADING.finditer(text))
    return {int(m.group(1)): text[m.start():(marks[i + 1].start() if i + 1 < len(marks)
                                              else len(text))]
            for i, m in enumerate(marks)}


def source(rel: str) -> str:
    return (ROOT / rel).read_text(encoding="utf-8")


def python_sources(*folders: str) -> dict[str, str]:
    return {str(p.relative_to(ROOT)): p.read_text(encoding="utf-8")
            for f in folders for p in sorted((ROOT / f).rglob("*.py"))}


# --------------------------------------------------------------------------- (a) citations


def test_no_file_cites_the_old_name():
    citing = [str(p.relative_to(ROOT)) for p in repo_files()
              if OLD_NAME.encode() in p.read_bytes()]
    assert not citing, f"cite docs/language.md instead of {OLD_NAME} in: {', '.join(citing)}"


# --------------------------------------------------------------------------- (b) sections


def cited_sections() -> dict[int, list[str]]:
    cited: dict[int, list[str]] = {}
    for p in repo_files():
        text = text_of(p)
        if text is None or "docs/language.md" not in text:
            continue
        for m in CITATION.finditer(text):
            for n in re.findall(r"§(\d+)", m.group(1)):
                cited.setdefault(int(n), []).append(str(p.relative_to(ROOT)))
    return cited


def test_citation_pattern():
    found = [re.findall(r"§(\d+)", m.group(1)) for m in CITATION.finditer(
        "(docs/language.md §5, §7). docs/language.md §3 (built-in variables) and §4 (node "
        "types, params) and docs/services.md §2; docs/language.md run result")]
    assert found == [["5", "7"], ["3", "4"]]


def test_cited_sections_exist():
    cited = cited_sections()
    assert len(cited) >= 5, f"expected the code to cite many sections, found {sorted(cited)}"
    have = set(sections(doc()))
    missing = {n: sorted(set(files)) for n, files in cited.items() if n not in have}
    assert not missing, f"docs/language.md has no section for citations: {missing}"


def test_sections_are_numbered_in_order():
    numbers = [int(m.group(1)) for m in SECTION_HEADING.finditer(doc())]
    assert numbers == list(range(1, len(numbers) + 1)), numbers
    titles = {int(m.group(1)): m.group(0) for m in SECTION_HEADING.finditer(doc())}
    # What each number means must not move: code cites these sections by number.
    for n, word in {1: "Program file", 2: "expressions", 3: "Variables", 4: "Node types",
                    5: "Plan-routines", 6: "Pre-planning", 7: "Diagnostics",
                    8: "Headless", 9: "Service ids"}.items():
        assert n in titles, f"§{n} is missing"
        line = doc()[doc().index(titles[n]):].split("\n", 1)[0]
        assert word in line, f"§{n} should be about {word!r}: {line!r}"


def test_relative_links_resolve():
    for target in re.findall(r"\]\(([^)\s]+)\)", doc()):
        if "://" in target or target.startswith("#"):
            continue
        path = target.split("#", 1)[0]
        assert (DOC.parent / path).exists(), f"docs/language.md links to missing {target}"


# --------------------------------------------------------------------------- (c) codes, nodes


def compiler_codes() -> dict[str, str]:
    """Every diagnostic code the compiler (and ``kilobot check``) can emit → where it is."""
    codes: dict[str, str] = {}
    for rel in ("interpreter/compiler.py", "interpreter/program.py"):
        for c in re.findall(rf"[\"']({CODE})[\"']", source(rel)):
            codes.setdefault(c, rel)
    # Problems node types return from prepare()/check_cell(): [("E_…", param, message)].
    for rel, text in python_sources("interpreter/nodes").items():
        for c in re.findall(rf"\[\(\s*[\"']({CODE})[\"']\s*,", text):
            codes.setdefault(c, rel)
    for c in re.findall(rf"code=[\"']({CODE})[\"']", source("app/commands/check.py")):
        codes.setdefault(c, "app/commands/check.py")
    return codes


def run_error_codes() -> dict[str, str]:
    """Every error code a run can end with → where it is."""
    pats = [rf"NodeError\(\s*[\"']({CODE})[\"']", rf"RunError\(\s*[\"']({CODE})[\"']",
            rf"\.fault\(\s*[\"']({CODE})[\"']", rf"_fail\(\s*\w+,\s*[\"']({CODE})[\"']",
            rf"_not_started\(\s*[\"']({CODE})[\"']", rf"[\"']code[\"']:\s*[\"']({CODE})[\"']"]
    codes: dict[str, str] = {}
    for rel, text in python_sources("interpreter", "app").items():
        for pat in pats:
            for c in re.findall(pat, text):
                codes.setdefault(c, rel)
    return codes


def test_code_collection_finds_the_known_codes():
    comp = compiler_codes()
    assert {"E_FORMAT", "E_UNWIRED_PORT", "E_BAD_EXPRESSION", "E_BAD_PARAM",
            "W_READ_BEFORE_WRITE", "E_CELL"} <= set(comp), sorted(comp)
    run = run_error_codes()
    assert {"E_UNHANDLED_EXCEPTION", "E_ROBOT_STOP", "E_COMPILE", "E_ABORTED"} <= set(run), \
        sorted(run)


def test_every_compiler_code_is_in_the_diagnostics_section():
    s7 = sections(doc())[7]
    missing = {c: where for c, where in compiler_codes().items()
               if not re.search(rf"`{c}`", s7)}
    assert not missing, f"diagnostic codes not in docs/language.md §7: {missing}"


def test_every_run_error_code_is_in_the_headless_section():
    s8 = sections(doc())[8]
    missing = {c: where for c, where in run_error_codes().items()
               if not re.search(rf"`{c}`", s8)}
    assert not missing, f"run error codes not in docs/language.md §8: {missing}"


def test_documented_codes_exist():
    code_text = "\n".join(python_sources("interpreter", "app").values())
    stale = sorted(c for c in set(re.findall(rf"`({CODE})`", doc()))
                   if not re.search(rf"[\"']{c}[\"']", code_text))
    assert not stale, f"docs/language.md names codes no code emits: {stale}"


def test_every_node_type_is_documented():
    from interpreter.registry import default_registry

    lang = doc()
    nodes_headings = set(re.findall(r"^### (\w+)", NODES_DOC.read_text(encoding="utf-8"), re.M))
    types = [cls.type for cls in default_registry().node_types()]
    assert len(types) > 10
    missing = [t for t in types if f"`{t}`" not in lang and t not in nodes_headings]
    assert not missing, f"node types in neither docs/language.md nor docs/nodes.md: {missing}"


def test_node_tables_name_registered_types():
    from interpreter.registry import default_registry

    reg = default_registry()
    s4 = sections(doc())[4]
    named = []
    for line in s4.splitlines():
        cells = line.split("|")
        if len(cells) > 2 and not set(cells[1].strip()) <= set("-") and cells[1].strip() != "type":
            named += re.findall(r"`(\w+)`", cells[1])
    assert len(named) > 10, named
    unknown = [t for t in named if t not in reg]
    assert not unknown, f"docs/language.md §4 lists node types the registry lacks: {unknown}"
