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
          "tokenizer", "lm", "memory", "refine", "evaluators", "pipeline", "timeline", "outputs", "eval", "train",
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


def _module_imports() -> dict[str, set[str]]:
    """Module → the smoogpt modules it imports (lazy imports inside functions included)."""
    modules = {}
    for path in (REPO / "smoogpt").rglob("*.py"):
        name = ".".join(path.relative_to(REPO).with_suffix("").parts)
        modules[name.removesuffix(".__init__")] = path

    def resolve(name: str) -> str:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name

    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = package.split(".")[:len(package.split(".")) - node.level + 1] if node.level else []
                module = ".".join(base + ([node.module] if node.module else [])) if node.level else node.module or ""
                if module.startswith("smoogpt"):
                    # "from smoogpt.text import describer" imports the module describer
                    targets.update(resolve(f"{module}.{a.name}") if f"{module}.{a.name}" in modules else resolve(module)
                                   for a in node.names)
            elif isinstance(node, ast.Import):
                targets.update(resolve(a.name) for a in node.names if a.name.startswith("smoogpt"))
        graph[name] = targets - {name, "smoogpt"}
    return graph


def test_no_module_imports_itself_through_others():
    graph = _module_imports()
    circles = []
    for start in sorted(graph):          # a path back to `start` through its imports is a circle
        stack, seen = [(start, (start,))], set()
        while stack:
            node, path = stack.pop()
            for target in sorted(graph.get(node, ())):
                if target == start:
                    circles.append(" → ".join(path + (start,)))
                elif target not in seen and target in graph:
                    seen.add(target)
                    stack.append((target, path + (target,)))
    assert not circles, "import circles:\n" + "\n".join(sorted(set(circles)))
