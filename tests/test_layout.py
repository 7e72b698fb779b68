"""The package reads top to bottom along the data flow: a stage imports only the stages
before it (lazy imports inside functions included), so the import plan has no upward arrow
and no circle."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# Lowest first, as in the README's layout section. A module or package may import only those listed
# before it (and itself).
STAGES = ("errors", "timing", "skeleton", "paths", "checkpoint", "motion", "data", "render", "text",
          "tokenizer", "lm", "memory", "refine", "evaluators", "pipeline", "outputs", "eval", "train",
          "study", "cli", "__main__")


def _stage_of(path: Path) -> str:
    relative = path.relative_to(REPO / "smoogpt")
    return relative.parts[0] if len(relative.parts) > 1 else relative.stem


def _imported_stages(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("smoogpt"):
            parts = node.module.split(".")
            # "from smoogpt import skeleton, pipeline" imports the named modules
            names = [a.name for a in node.names] if len(parts) == 1 else [parts[1]]
        elif isinstance(node, ast.Import):
            names = [a.name.split(".")[1] for a in node.names if a.name.startswith("smoogpt.")]
        found.update(names)
    return found


def test_every_stage_imports_only_the_stages_before_it():
    order = {name: i for i, name in enumerate(STAGES)}
    upward = []
    for path in sorted((REPO / "smoogpt").rglob("*.py")):
        stage = _stage_of(path)
        if stage == "__init__":
            continue
        assert stage in order, f"{path} is in no stage of STAGES: add it in its place"
        for target in _imported_stages(path) - {stage}:
            if target not in order:
                continue   # names such as `__version__`
            if order[target] > order[stage]:
                upward.append(f"{path.relative_to(REPO)}: {stage} imports {target}")
    assert not upward, "upward imports:\n" + "\n".join(upward)


def test_the_stage_list_knows_every_package():
    packages = {p.name for p in (REPO / "smoogpt").iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    modules = {p.stem for p in (REPO / "smoogpt").glob("*.py") if p.stem != "__init__"}
    assert packages | modules <= set(STAGES)
