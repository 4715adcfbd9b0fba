"""The code's shape, measured with ``ast``: layers point down, SUMO's XML through a library."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# a package may import only those below it: sumo_scenarios <- nnmpc <- cosim <- training
ABOVE = {
    "sumo_scenarios": {"nnmpc", "cosim", "training"},
    "nnmpc": {"cosim", "training", "libsumo", "traci"},
}


def _modules(package: str):
    for path in sorted((ROOT / package).rglob("*.py")):
        yield path, ast.parse(path.read_text(), filename=str(path))


@pytest.mark.parametrize("package", sorted(ABOVE))
def test_layers_point_down(package):
    wrong = []
    for path, tree in _modules(package):
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            else:
                continue
            wrong += [
                f"{path.relative_to(ROOT)}: {n}" for n in names if n.split(".")[0] in ABOVE[package]
            ]
    assert not wrong


def test_sumo_xml_is_written_through_a_library_not_by_concatenation():
    """No string in our packages spells an XML declaration or an element's opening tag."""
    found = []
    for package in ("sumo_scenarios", "cosim", "nnmpc", "training"):
        for path, tree in _modules(package):
            for node in ast.walk(tree):
                if isinstance(node, ast.Constant) and isinstance(node.value, str):
                    text = node.value.lstrip()
                    if text.startswith("<?xml") or (text.startswith("<") and text[1:2].isalpha()):
                        found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {text[:30]!r}")
    assert not found


def test_the_environment_drives_the_simulation_only_through_its_one_step():
    """cosim/env.py calls no phase of a tick: the simulation's own methods it calls are its
    lifecycle, the one step and the expert's command (its parts it may query)."""
    tree = ast.parse((ROOT / "cosim" / "env.py").read_text())
    called = {
        node.func.attr
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and isinstance(node.func.value, ast.Name)
        and node.func.value.id == "sim"
    }
    assert called and called <= {"start", "step", "close", "planned_command", "summary"}, called


MAX_CLASS_LINES = 250
MAX_FUNCTION_LINES = 80
PARSER_BUILDERS = {"_build_parser"}  # argument-parser builders: one statement per option


def test_no_class_over_250_lines_and_no_function_over_80():
    long = []
    for package in ("cosim", "nnmpc"):
        for path, tree in _modules(package):
            for node in ast.walk(tree):
                if not isinstance(node, ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
                    continue
                size = node.end_lineno - node.lineno + 1
                if isinstance(node, ast.ClassDef) and size > MAX_CLASS_LINES:
                    long.append(f"{path.relative_to(ROOT)}: class {node.name}, {size} lines")
                is_function = isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
                if is_function and size > MAX_FUNCTION_LINES and node.name not in PARSER_BUILDERS:
                    long.append(f"{path.relative_to(ROOT)}: {node.name}(), {size} lines")
    assert not long
