"""The package's import graph (ast over panodp_mjx/**/*.py, function-level imports included): the library never
imports the checkout's `train` / `eval` folders, and no panodp_mjx module reaches itself through imports."""

import ast
import os

import pytest

import panodp_mjx

PKG_DIR = os.path.dirname(os.path.abspath(panodp_mjx.__file__))
FORBIDDEN_TOP = ("train", "eval")


def _modules() -> dict[str, str]:
    """{dotted module name: file} of every .py file under panodp_mjx/ (a package is its __init__)."""
    root = os.path.dirname(PKG_DIR)
    out = {}
    for folder, _, files in os.walk(PKG_DIR):
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(folder, f)
                name = os.path.relpath(path, root)[:-3].replace(os.sep, ".")
                out[name[:-len(".__init__")] if name.endswith(".__init__") else name] = path
    return out


def _imports(name: str, path: str, mods: dict[str, str]) -> list[tuple[str, int]]:
    """(imported dotted name, line) of every import statement in the file, at any depth (lazy ones too).

    `from P import x` yields P.x when that is a module of the package, else P; relative imports are resolved."""
    tree = ast.parse(open(path).read(), path)
    package = name.split(".") if path.endswith("__init__.py") else name.split(".")[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            for a in node.names:
                sub = f"{mod}.{a.name}"
                out.append((sub if sub in mods else mod, node.lineno))
    return out


def _graph() -> tuple[dict[str, set[str]], list[str]]:
    """(edges among panodp_mjx modules, forbidden imports as 'module:line -> target')."""
    mods = _modules()
    edges, bad = {m: set() for m in mods}, []
    for m, path in mods.items():
        for target, line in _imports(m, path, mods):
            if target.split(".")[0] in FORBIDDEN_TOP:
                bad.append(f"{m}:{line} -> {target}")
            # `import panodp_mjx.a.b` also runs the parents' __init__, which never counts as a circle by itself.
            if target in mods and target != m:
                edges[m].add(target)
    return edges, bad


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, stack, on_stack, out, counter = {}, {}, [], set(), [], [0]
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(edges[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def test_the_package_never_imports_train_or_eval():
    _, bad = _graph()
    assert not bad, "panodp_mjx imports the checkout's driver folders: " + "; ".join(bad)


def test_no_import_circle_in_the_package():
    edges, _ = _graph()
    assert len(edges) > 40 and edges["panodp_mjx.cli"], "the walk found too few modules"
    cycles = _cycles(edges)
    assert not cycles, "import circles (lazy imports count): " + "; ".join(" <-> ".join(c) for c in cycles)


def test_the_cycle_finder_finds_circles():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


LAYERS = ("base", "sim", "control", "learn", "studies", "front door")


def _documented_layers() -> dict[str, str]:
    """{module file relative to panodp_mjx/: layer} from docs/ARCHITECTURE.md's module table."""
    import re
    doc = open(os.path.join(os.path.dirname(PKG_DIR), "docs", "ARCHITECTURE.md")).read()
    rows = re.findall(r"^\| (" + "|".join(LAYERS) + r") \| `([\w/]+\.py)` \|", doc, flags=re.M)
    out = {}
    for layer, rel in rows:
        assert rel not in out, f"docs/ARCHITECTURE.md lists {rel} twice"
        out[rel] = layer
    return out


def _rel(module: str) -> str:
    parts = module.split(".")[1:]
    path = os.path.join(PKG_DIR, *parts)
    return "/".join(parts + ["__init__.py"]) if os.path.isdir(path) else "/".join(parts) + ".py"


def test_every_module_is_documented_in_a_layer_and_imports_no_later_layer():
    edges, _ = _graph()
    layers = _documented_layers()
    files = {_rel(m) for m in edges}
    assert files == set(layers), (f"docs/ARCHITECTURE.md's module table: missing {sorted(files - set(layers))}, "
                                  f"no such module {sorted(set(layers) - files)}")
    upward = [f"{_rel(m)} ({layers[_rel(m)]}) -> {_rel(t)} ({layers[_rel(t)]})" for m, ts in sorted(edges.items())
              for t in sorted(ts) if LAYERS.index(layers[_rel(t)]) > LAYERS.index(layers[_rel(m)])]
    assert not upward, "imports into a later layer: " + "; ".join(upward)


def test_the_learned_controllers_are_one_list_of_registered_controllers_with_shipped_policies():
    import os
    from panodp_mjx import jsonio, resources
    from panodp_mjx.controllers import base
    learned = resources.LEARNED_CONTROLLERS
    assert set(learned) <= set(base.CONTROLLER_NAMES) and jsonio.LEARNED_METHODS is learned
    policies = resources.POLICY_CONTROLLERS  # the learned rows and the Table I ablations
    assert policies[:len(learned)] == learned and set(policies) <= set(base.CONTROLLER_NAMES)
    assert set(resources.SHIPPED_POLICIES) == set(policies) and tuple(resources.DEFAULT_POLICIES) == learned
    base._load_all()
    assert all(name in base._REGISTRY for name in policies)
    assert all(os.path.isfile(os.path.join(resources.shipped_policy_dir(n), "params.msgpack")) for n in policies)
    with pytest.raises(KeyError, match="no shipped policy for 'dcbf'"):
        resources.shipped_policy_dir("dcbf")
    # no hand-written copy of the list left in the package
    root = os.path.dirname(resources.__file__)
    copies = [os.path.relpath(os.path.join(d, f), root) for d, _, fs in os.walk(root) for f in fs if f.endswith(".py")
              and ('("panodp", "dpd")' in open(os.path.join(d, f)).read())]
    assert copies == ["resources.py"], copies
