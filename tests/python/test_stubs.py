"""The type stubs describe the module as built: every public class, method, property and
function of epc._core has a stub, every stub exists, and the package re-exports them."""
import ast
import inspect
import pathlib

import epc
import epc._core as core

PACKAGE = pathlib.Path(epc.__file__).parent


def stub_names(path):
    tree = ast.parse(path.read_text())
    classes, functions = {}, set()
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            members = set()
            for n in node.body:
                if isinstance(n, ast.FunctionDef):
                    members.add(n.name)
                elif isinstance(n, ast.AnnAssign):
                    members.add(n.target.id)
                elif isinstance(n, ast.Assign):
                    members |= {t.id for t in n.targets}
            classes[node.name] = members
        elif isinstance(node, ast.FunctionDef):
            functions.add(node.name)
    return classes, functions


def public(obj):
    return {n for n in vars(obj) if not n.startswith("_")}


def test_core_stubs_match_the_extension():
    classes, functions = stub_names(PACKAGE / "_core.pyi")
    runtime_classes = {n for n, o in vars(core).items() if inspect.isclass(o)
                       and not n.startswith("_")}
    runtime_functions = {n for n, o in vars(core).items() if callable(o)
                         and not inspect.isclass(o) and not n.startswith("_")}
    assert set(classes) == runtime_classes
    assert functions == runtime_functions
    for name, members in classes.items():
        cls = getattr(core, name)
        if issubclass(cls, BaseException):
            continue
        expected = public(cls)
        if name == "QueryStatus":  # pybind11's enum machinery
            expected = set(cls.__members__)
            members = {m for m in members if m.isupper()}
        assert {m for m in members if not m.startswith("_")} == expected, name


def test_package_stubs_and_exports():
    _, functions = stub_names(PACKAGE / "__init__.pyi")
    tree = ast.parse((PACKAGE / "__init__.pyi").read_text())
    reexported = {a.asname for n in tree.body if isinstance(n, ast.ImportFrom)
                  and n.module == "_core" for a in n.names}
    assert reexported | functions == set(epc.__all__)
    for name in epc.__all__:
        assert getattr(epc, name).__doc__, name
