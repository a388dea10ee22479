"""Regenerate every generated file of the repository (docs and, later, web types).

``python scripts/generate.py`` writes them; ``--check`` exits 1 and names the
stale ones instead (the test suite runs that).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def _cell_docs() -> str:
    """The cell file reference, then the hand-written worked example (``docs/src/``)."""
    from planner.cell import _docs

    example = (ROOT / "docs" / "src" / "custom_robot.md").read_text(encoding="utf-8")
    return _docs() + "\n" + example


def _web_types() -> str:
    from app.tsgen import web_types

    return web_types()


#: Put into docs/nodes.md after its opening paragraph: where the rest of the language is.
_LANGUAGE_LINK = ("The language these nodes belong to (program file, expressions, variables,\n"
                  "routines and plan-routines, pre-planning, diagnostics, `kilobot check`/`run`\n"
                  "and the run result) is specified in [language.md](language.md).")


def _node_docs() -> str:
    from interpreter.registry import node_reference

    head, sep, rest = node_reference().partition("\n\n")
    first, sep2, rest = rest.partition("\n\n")
    return head + sep + first + sep2 + _LANGUAGE_LINK + "\n\n" + rest


def _scene_docs() -> str:
    from app.sim.scene import _docs

    return _docs()


def _motion_problems(name: str) -> Callable[[], str]:
    def make() -> str:
        import runpy

        mod = runpy.run_path(str(ROOT / "benchmarks" / "problems" / "make_problems.py"))
        return mod["texts"]()[name]

    return make


# Each generated file: path relative to the repository, and the function producing its text.
GENERATED: dict[str, Callable[[], str]] = {
    "benchmarks/problems/ur5_random.json": _motion_problems("ur5_random.json"),
    "docs/cells.md": _cell_docs,
    "docs/nodes.md": _node_docs,
    "docs/scenes.md": _scene_docs,
    "web/src/generated/api.ts": _web_types,
}


def main(argv: list[str]) -> int:
    check = "--check" in argv
    stale = []
    for rel, make in GENERATED.items():
        path = ROOT / rel
        text = make()
        if check:
            if not path.exists() or path.read_text(encoding="utf-8") != text:
                stale.append(rel)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
    if stale:
        print("stale generated files (run `python scripts/generate.py`): " + ", ".join(stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
