"""Every public function of ``core`` documents its parameters and what it returns (numpy style).

Public: a module-level function named in its module's ``__all__`` (or, without
``__all__``, not starting with ``_``), and a method not starting with ``_``
of such a class (properties left out), in a module whose name does not start
with ``_``. Each parameter but ``self`` / ``cls`` must be listed in a
``Parameters`` section (``name : type`` or ``a, b : type``; ``*args`` and
``**kwargs`` by their names), and a function that returns or yields a value
needs a ``Returns`` or ``Yields`` section.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SECTION = r"^\s*{}\n\s*-{{3,}}\n"
NEXT_SECTION = re.compile(r"^\s*(Returns|Yields|Raises|Notes|Examples|See Also|References)\n\s*-{3,}", re.M)
ENTRY = re.compile(r"^(\s*)(\*{0,2}\w+(?:\s*,\s*\*{0,2}\w+)*)\s*(?::|$)")


def _public(tree: ast.Module) -> list[tuple[str, ast.FunctionDef, bool]]:
    names = None
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "__all__" for t in node.targets):
            names = set(ast.literal_eval(node.value))

    def public(name: str) -> bool:
        return name in names if names is not None else not name.startswith("_")

    out = []
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and public(node.name):
            out.append((node.name, node, False))
        elif isinstance(node, ast.ClassDef) and public(node.name):
            for sub in node.body:
                if not isinstance(sub, ast.FunctionDef) or sub.name.startswith("_"):
                    continue
                decorators = {ast.unparse(d) for d in sub.decorator_list}
                if "property" not in decorators and not any(d.endswith(".setter") for d in decorators):
                    out.append((f"{node.name}.{sub.name}", sub, True))
    return out


def _parameters(fn: ast.FunctionDef, method: bool) -> list[str]:
    a = fn.args
    names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
    if method and names and names[0] in ("self", "cls"):
        names = names[1:]
    return names + [x.arg for x in (a.vararg, a.kwarg) if x is not None]


def _listed(doc: str) -> set[str] | None:
    """The names a ``Parameters`` section lists, or None without one."""
    parts = re.split(SECTION.format("Parameters"), doc, maxsplit=1, flags=re.M)
    if len(parts) < 2:
        return None
    section = NEXT_SECTION.split(parts[1], maxsplit=1)[0]
    lines = [ln for ln in section.splitlines() if ln.strip()]
    indent = min((len(ln) - len(ln.lstrip()) for ln in lines), default=0)
    names = set()
    for line in lines:
        m = ENTRY.match(line)
        if m and len(m.group(1)) == indent:
            names |= {n.strip().lstrip("*") for n in m.group(2).split(",")}
    return names


def _gives_value(fn: ast.FunctionDef) -> bool:
    """Whether ``fn`` itself (not a function nested in it) returns a value or yields."""
    todo = list(fn.body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        if isinstance(node, ast.Return) and node.value is not None:
            return True
        if isinstance(node, (ast.Yield, ast.YieldFrom)):
            return True
        todo.extend(ast.iter_child_nodes(node))
    return False


def undocumented(source: str) -> list[str]:
    """What the public functions of one module's ``source`` leave undocumented, one line each."""
    problems = []
    for name, fn, method in _public(ast.parse(source)):
        doc = ast.get_docstring(fn) or ""
        params = _parameters(fn, method)
        listed = _listed(doc)
        if params and listed is None:
            problems.append(f"{name}: no Parameters section")
        elif params:
            missing = [p for p in params if p not in listed]
            if missing:
                problems.append(f"{name}: parameters not documented: {', '.join(missing)}")
        if _gives_value(fn) and not re.search(SECTION.format("(Returns|Yields)"), doc, re.M):
            problems.append(f"{name}: no Returns section")
    return problems


def test_every_public_function_of_core_documents_parameters_and_returns():
    problems = []
    for path in sorted((ROOT / "core").rglob("*.py")):
        if path.name.startswith("_") and path.name != "__init__.py":
            continue
        problems += [f"{path.relative_to(ROOT)}: {p}" for p in undocumented(path.read_text())]
    assert not problems, "\n".join(problems)


def test_the_check_finds_what_is_missing():
    source = '''
__all__ = ["good", "bare", "partial", "silent", "Thing"]

def good(a, b=1, *rest, **options):
    """Sum.

    Parameters
    ----------
    a, b : int
        Terms.
    *rest : int
        More terms.
    **options
        Ignored.

    Returns
    -------
    int
        The sum.
    """
    return a + b

def bare(a):
    """No sections."""
    return a

def partial(a, b):
    """One of two.

    Parameters
    ----------
    a : int
        listed; b : int is prose, not an entry

    Returns
    -------
    int
    """
    return a

def silent():
    """Gives a value without saying so."""
    return 1

def _private(a):
    return a

class Thing:
    def method(self, x):
        """Documents nothing."""
        def inner():
            return x
'''
    assert undocumented(source) == [
        "bare: no Parameters section", "bare: no Returns section",
        "partial: parameters not documented: b", "silent: no Returns section",
        "Thing.method: no Parameters section"]
