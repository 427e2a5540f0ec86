"""The one direction of imports: app uses vbt_core, never the reverse (ARCHITECTURE.md)."""

import ast
from pathlib import Path

import vbt_core


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def test_vbt_core_never_imports_app_a_web_framework_or_a_database():
    root = Path(vbt_core.__file__).parent
    files = sorted(root.rglob("*.py"))
    assert len(files) > 30
    banned = ("app", "fastapi", "sqlalchemy", "alembic", "uvicorn", "viser")
    for path in files:
        for name in imported_modules(path):
            assert name.split(".")[0] not in banned, f"{path.relative_to(root)} imports {name}"
