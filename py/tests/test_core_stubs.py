"""The stubs in ``tactile/_core.pyi`` describe the built extension exactly.

Every public name of ``tactile._core`` must be declared in the stub and every
declared name must exist; functions and methods must agree on their parameter
names, order, kinds and which ones have defaults; classes must agree on their
bases and members. A divergence in either direction fails.
"""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

import tactile
from tactile import _core

STUB = Path(tactile.__file__).with_name("_core.pyi")

# Members every class inherits from `object` or `BaseException`; they are not
# part of the API the stub must restate.
_INHERITED = set(dir(object)) | set(dir(BaseException))


def _stub_tree() -> ast.Module:
    return ast.parse(STUB.read_text(encoding="utf-8"), filename=str(STUB))


def _is_public(name: str) -> bool:
    return not name.startswith("_") or name in {"__version__", "__new__", "__init__", "__len__", "__getitem__", "__iter__", "__repr__", "__eq__"}


def _top_level(tree: ast.Module) -> dict[str, ast.stmt]:
    out: dict[str, ast.stmt] = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            out[node.name] = node
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = node
        elif isinstance(node, ast.Assign):
            for target in node.targets:
                if isinstance(target, ast.Name):
                    out[target.id] = node
    return {k: v for k, v in out.items() if _is_public(k) and k != "__all__"}


def _stub_params(fn: ast.FunctionDef, *, drop_first: bool) -> list[tuple[str, str, bool]]:
    """(name, kind, has_default) for each parameter, as `inspect` would report them."""
    args = fn.args
    out: list[tuple[str, str, bool]] = []
    positional = args.posonlyargs + args.args
    n_defaults = len(args.defaults)
    first_default = len(positional) - n_defaults
    for i, a in enumerate(positional):
        kind = "POSITIONAL_ONLY" if i < len(args.posonlyargs) else "POSITIONAL_OR_KEYWORD"
        out.append((a.arg, kind, i >= first_default))
    if args.vararg is not None:
        out.append((args.vararg.arg, "VAR_POSITIONAL", False))
    for a, d in zip(args.kwonlyargs, args.kw_defaults):
        out.append((a.arg, "KEYWORD_ONLY", d is not None))
    if args.kwarg is not None:
        out.append((args.kwarg.arg, "VAR_KEYWORD", False))
    if drop_first and out:
        out = out[1:]
    return out


def _runtime_params(obj: object) -> list[tuple[str, str, bool]]:
    sig = inspect.signature(obj)  # type: ignore[arg-type]
    return [(p.name, p.kind.name, p.default is not inspect.Parameter.empty) for p in sig.parameters.values()]


def _decorators(fn: ast.FunctionDef) -> set[str]:
    names = set()
    for d in fn.decorator_list:
        if isinstance(d, ast.Name):
            names.add(d.id)
        elif isinstance(d, ast.Attribute):
            names.add(d.attr)
    return names


def _runtime_public(module: object) -> set[str]:
    return {n for n in dir(module) if _is_public(n) and not n.startswith("__") or n == "__version__"}


def test_the_stub_declares_every_public_name_of_the_module_and_nothing_else() -> None:
    declared = set(_top_level(_stub_tree()))
    present = _runtime_public(_core)
    assert sorted(present - declared) == [], "in _core but missing from _core.pyi"
    assert sorted(declared - present) == [], "in _core.pyi but missing from _core"


def test_the_stub_all_lists_the_public_names() -> None:
    tree = _stub_tree()
    all_nodes = [n for n in tree.body if isinstance(n, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in n.targets)]
    assert len(all_nodes) == 1, "_core.pyi must define __all__ once"
    listed = set(ast.literal_eval(all_nodes[0].value))
    assert listed == set(_top_level(tree)) - {"__version__"}


def _functions() -> list[tuple[str, ast.FunctionDef]]:
    return [(n, f) for n, f in _top_level(_stub_tree()).items() if isinstance(f, ast.FunctionDef)]


def _classes() -> list[tuple[str, ast.ClassDef]]:
    return [(n, c) for n, c in _top_level(_stub_tree()).items() if isinstance(c, ast.ClassDef)]


@pytest.mark.parametrize(("name", "fn"), _functions(), ids=lambda v: v if isinstance(v, str) else "")
def test_function_signatures_match_the_stub(name: str, fn: ast.FunctionDef) -> None:
    runtime = getattr(_core, name)
    assert _runtime_params(runtime) == _stub_params(fn, drop_first=False), name
    assert inspect.getdoc(runtime), f"{name} has no docstring"


def _method_cases() -> list[tuple[str, str, ast.FunctionDef]]:
    cases = []
    for cname, cls in _classes():
        for node in cls.body:
            if isinstance(node, ast.FunctionDef):
                cases.append((cname, node.name, node))
    return cases


@pytest.mark.parametrize(("cname", "mname", "fn"), _method_cases(), ids=lambda v: v if isinstance(v, str) else "")
def test_method_signatures_match_the_stub(cname: str, mname: str, fn: ast.FunctionDef) -> None:
    cls = getattr(_core, cname)
    decorators = _decorators(fn)
    raw = inspect.getattr_static(cls, mname)
    if "property" in decorators:
        assert inspect.isdatadescriptor(raw) and not inspect.isroutine(raw), f"{cname}.{mname} is not a property"
        assert raw.__doc__, f"{cname}.{mname} has no docstring"
        return
    if mname == "__new__":
        assert _runtime_params(cls) == _stub_params(fn, drop_first=True), f"{cname}.{mname}"
        return
    if mname.startswith("__"):
        assert inspect.isroutine(getattr(cls, mname)), f"{cname}.{mname} is missing"
        return  # slot wrappers carry CPython's own signatures
    runtime = getattr(cls, mname)
    assert inspect.getdoc(runtime), f"{cname}.{mname} has no docstring"
    if "staticmethod" in decorators:
        assert isinstance(raw, staticmethod), f"{cname}.{mname} is not a staticmethod"
        assert _runtime_params(runtime) == _stub_params(fn, drop_first=False), f"{cname}.{mname}"
    elif "classmethod" in decorators:
        assert getattr(runtime, "__self__", None) is cls, f"{cname}.{mname} is not a classmethod"
        assert _runtime_params(runtime) == _stub_params(fn, drop_first=True), f"{cname}.{mname}"
    else:
        assert inspect.ismethoddescriptor(raw), f"{cname}.{mname} is not an instance method"
        params = _runtime_params(raw)
        assert params[:1] and params[0][0] == "self", f"{cname}.{mname} is not an instance method"
        assert params[1:] == _stub_params(fn, drop_first=True), f"{cname}.{mname}"


@pytest.mark.parametrize(("cname", "cls"), _classes(), ids=lambda v: v if isinstance(v, str) else "")
def test_classes_match_the_stub_in_bases_and_members(cname: str, cls: ast.ClassDef) -> None:
    runtime = getattr(_core, cname)
    assert isinstance(runtime, type), f"{cname} is not a class"
    stub_bases = [b.id if isinstance(b, ast.Name) else ast.unparse(b) for b in cls.bases]
    runtime_bases = [b.__name__ for b in runtime.__bases__ if b is not object]
    assert runtime_bases == stub_bases, cname
    declared = set()
    for node in cls.body:
        if isinstance(node, ast.FunctionDef):
            declared.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            declared.add(node.target.id)
    present = {n for n in vars(runtime) if not n.startswith("_")}
    present |= {n for n in vars(runtime) if n in {"__len__", "__getitem__", "__iter__", "__repr__", "__eq__"}}
    if not issubclass(runtime, BaseException):
        present |= {"__new__"} if "__new__" in vars(runtime) else set()
    declared_public = {n for n in declared if not n.startswith("_") or n in {"__len__", "__getitem__", "__iter__", "__repr__", "__eq__", "__new__"}}
    assert sorted(present - declared_public) == [], f"{cname}: members missing from the stub"
    assert sorted(declared_public - present) == [], f"{cname}: stub members missing at runtime"
    if not issubclass(runtime, BaseException):
        assert inspect.getdoc(runtime), f"{cname} has no docstring"


def test_the_package_reexports_the_core_api() -> None:
    missing = [n for n in _core.__all__ if not hasattr(tactile, n)] if hasattr(_core, "__all__") else []
    assert missing == []
    for name in _runtime_public(_core) - {"__version__"}:
        assert getattr(tactile, name) is getattr(_core, name), name
        assert name in tactile.__all__, name


def test_no_core_name_is_shadowed_by_a_submodule_of_the_package() -> None:
    import pkgutil

    submodules = {m.name for m in pkgutil.iter_modules(tactile.__path__)}
    assert sorted(submodules & _runtime_public(_core)) == []
