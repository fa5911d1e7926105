"""The package's dependency direction (README, "Layout"): lower layers never import higher ones."""

import ast
from pathlib import Path

import prodrive

ORDER = [
    "geometry",
    "datatypes",
    "maps",
    "data",
    "world",
    "scoring",
    "models",
    "agents",
    "training",
    "evaluation",
    "viz",
    "cli",
]
# Same-rank packages that must not import each other either.
RANK = {name: i for i, name in enumerate(ORDER)}
RANK["scoring"] = RANK["world"]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("prodrive."):
            out.add(node.module.split(".")[1])
        elif isinstance(node, ast.Import):
            out.update(a.name.split(".")[1] for a in node.names if a.name.startswith("prodrive."))
    return out


def test_no_package_imports_a_higher_layer():
    root = Path(prodrive.__file__).parent
    bad = []
    for pkg in ORDER:
        for f in (root / pkg).rglob("*.py") if (root / pkg).is_dir() else []:
            for dep in _imports(f):
                if dep in RANK and RANK[dep] > RANK[pkg] and not (pkg == "data" and dep == "maps"):
                    bad.append(f"{f.relative_to(root)} imports prodrive.{dep}")
                if dep in RANK and RANK[dep] == RANK[pkg] and dep != pkg:
                    bad.append(f"{f.relative_to(root)} imports same-rank prodrive.{dep}")
    assert not bad, bad
