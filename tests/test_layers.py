"""The package's imports point one way: nothing low imports anything high."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "exodesign"
# rank within the design card's layers: a module may import only modules of strictly lower rank
LAYERS = {
    "checks": 0, "paper": 0, "manifold_compat": 0, "conic": 1, "profile": 2, "routing": 3, "routing_casadi": 4,   # geometry
    "human": 5, "estimator": 6, "tissue": 6, "elastic": 6,                     # body, tissue, belt
    "fitting": 7, "calibration": 7, "optimize": 8,                             # fits, optimization
    "design": 9,                                                               # the record
    "mesh": 10, "control": 10,                                                 # parts, controller
    "plots": 11, "cli": 12,                                                    # figures, CLI
}
MATH = ("checks", "conic", "profile", "routing", "human", "estimator", "tissue", "elastic")


def imports(module):
    tree = ast.parse((PKG / f"{module}.py").read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            out.add((node.module or "").split(".")[0])
        elif isinstance(node, ast.ImportFrom) and node.module:
            parts = node.module.split(".")
            out.add(parts[1] if parts[0] == "exodesign" and len(parts) > 1 else "ext:" + parts[0])
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                out.add(parts[1] if parts[0] == "exodesign" and len(parts) > 1 else "ext:" + parts[0])
    return out


def test_every_module_has_a_layer():
    mods = {p.stem for p in PKG.glob("*.py") if p.stem != "__init__"}
    assert mods == set(LAYERS)


@pytest.mark.parametrize("module", sorted(LAYERS))
def test_imports_point_down(module):
    for dep in imports(module):
        if not dep.startswith("ext:"):
            assert LAYERS[dep] < LAYERS[module], f"{module} (rank {LAYERS[module]}) imports {dep} (rank {LAYERS[dep]})"


@pytest.mark.parametrize("module", sorted(set(LAYERS) - {"plots"}))
def test_matplotlib_only_in_plots(module):
    assert "ext:matplotlib" not in imports(module)


@pytest.mark.parametrize("module", MATH)
def test_math_modules_have_no_casadi_at_top_level(module):
    tree = ast.parse((PKG / f"{module}.py").read_text())
    top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
    names = {a.name for n in top for a in n.names} | {getattr(n, "module", None) for n in top}
    assert "casadi" not in names


@pytest.mark.parametrize("module", sorted(LAYERS))
def test_module_has_all(module):
    tree = ast.parse((PKG / f"{module}.py").read_text())
    assert any(isinstance(n, ast.Assign) and any(getattr(t, "id", None) == "__all__" for t in n.targets)
               for n in tree.body), f"{module} has no __all__"
