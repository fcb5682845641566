"""The package's layering (docs/architecture.md): a folder imports only folders of lower
layers, so there are no import cycles between folders, and runtime code never imports the
data engine, the labeller, training or evaluation."""

import ast
from pathlib import Path

import graspapp

ROOT = Path(graspapp.__file__).resolve().parent
LAYERS = [
    {"errors"},
    {"graspapp", "config", "registry", "geometry", "client"},
    {"types"},
    {"robots"},
    {"models", "perception", "motion", "sim", "viz"},
    {"labeller", "generators", "ranking", "hardware"},
    {"data", "pipeline"},
    {"execution", "training"},
    {"evaluation", "calibration", "server", "viewer"},
    {"cli"},
]
LAYER = {unit: k for k, units in enumerate(LAYERS) for unit in units}
RUNTIME = {"perception", "generators", "ranking", "motion", "hardware", "pipeline", "execution"}
OFFLINE = {"data", "labeller", "training", "evaluation"}


def unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "graspapp"


def imports() -> list[tuple[str, str, str]]:
    """(importing file, its folder, imported folder) for every graspapp import, inside
    functions too."""
    out = []
    for f in ROOT.rglob("*.py"):
        rel = f.relative_to(ROOT.parent).with_suffix("")
        src = unit(".".join(p for p in rel.parts if p != "__init__"))
        for node in ast.walk(ast.parse(f.read_text())):
            names = ([node.module] if isinstance(node, ast.ImportFrom) and node.module else
                     [a.name for a in node.names] if isinstance(node, ast.Import) else [])
            out += [(str(rel), src, unit(n)) for n in names if n.startswith("graspapp")]
    return out


def test_every_folder_has_a_layer():
    folders = {unit(f"graspapp.{p.stem if p.is_file() else p.name}") for p in ROOT.iterdir()
               if (p.suffix == ".py" or (p / "__init__.py").exists())}
    assert folders - {"__init__"} <= set(LAYER), sorted(folders - set(LAYER))


def test_lower_layers_never_import_higher_ones():
    bad = [f"{f}: {a} imports {b}" for f, a, b in imports() if a != b and LAYER[b] >= LAYER[a]]
    assert not bad, "\n".join(bad)


def test_runtime_code_never_imports_offline_code():
    bad = [f"{f}: {a} imports {b}" for f, a, b in imports() if a in RUNTIME and b in OFFLINE]
    assert not bad, "\n".join(bad)


def test_the_layer_check_catches_a_cycle(tmp_path, monkeypatch):
    """The check itself can fail: a geometry module importing the pipeline is caught."""
    fake = tmp_path / "graspapp"
    (fake / "geometry").mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "geometry" / "__init__.py").write_text("from graspapp.pipeline import Pipeline\n")
    monkeypatch.setattr(__import__(__name__), "ROOT", fake)
    assert [(a, b) for _, a, b in imports()] == [("geometry", "pipeline")]
    assert LAYER["pipeline"] >= LAYER["geometry"]
