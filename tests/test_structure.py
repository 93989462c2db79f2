"""The package's import graph keeps its layers: no cycle, no import of a later layer, no private name shared.

Every module of ``urbangng`` is parsed with :mod:`ast`, never imported, and
every import of another urbangng module is an edge: at module level (run when
the module is imported), in a function (run when it is called), or under
``if TYPE_CHECKING:`` (read by type checkers only).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "urbangng"

#: The layers, lowest first. A module may import its own layer and the layers below it, never one above.
#: A module is in the layer of the longest name listed that is it or a package holding it.
LAYERS: list[tuple[str, ...]] = [
    # The package's shared vocabulary: one exception family, one validation vocabulary.
    ("urbangng._errors", "urbangng._lazy"),
    ("urbangng._validation",),
    # Foundations every stage uses: resource limits, safe file operations, CRSs, colours, the bundled data.
    # cluster: where work runs (a Dask client), for the batch runner and the tiled training; labels: what each
    # field, measure and layer is called and means, and how a value is rounded, for the styles and the reports.
    ("urbangng.resources", "urbangng.safefiles", "urbangng.projection", "urbangng.palette", "urbangng.datasets",
     "urbangng.cluster", "urbangng.labels"),
    # The output toolkit. DESIGN.md's data flow writes and draws after the domains, but the writer, the
    # styles and the maps take plain GeoDataFrames, arrays and duck-typed results and import no stage of
    # the pipeline; every stage's result reaches them when called (LayeredResult.to_file -> export,
    # .explore() and .plot() -> plot), as geopandas' GeoDataFrame reaches io/file.py and plotting.py. So
    # they sit under the pipeline: were they above it, each of those calls would be a reverse import,
    # and nothing would stop the writer from learning about meshes or domains.
    ("urbangng.geopackage", "urbangng.styles"),
    ("urbangng.export", "urbangng.plot"),
    # The results' protocol (to_gdfs, to_file, explore): Simplification and every domain result are one.
    ("urbangng.results",),
    # The pipeline, in DESIGN.md's order.
    ("urbangng.loaders",),
    # loaders.meshes reads back a TriangleMesh urbangng wrote: the loader of the mesh stage's own output.
    # barriers: the corridors a mesh must not bridge, cut from it as it is made.
    ("urbangng.mesh", "urbangng.loaders.meshes", "urbangng.barriers"),
    # tiling: GNG2D trained on tiles and stitched, the training stage of a region-sized run.
    ("urbangng.gng", "urbangng.tiling"),
    ("urbangng.reconstruction", "urbangng.layers"),
    # metrics.evaluate takes a Simplification and Simplification.evaluate calls it: one layer.
    ("urbangng.simplification", "urbangng.metrics"),
    ("urbangng.domains",),
    # The registry of planning uses, and the summary lines and the findings (a planner's words) it names for each.
    ("urbangng.analyses", "urbangng.summaries", "urbangng.findings"),
    # The faces, the case-study report, and the package's public facade (``urbangng/__init__.py``,
    # which imports every public name on first use).
    ("urbangng.cli", "urbangng.casestudy", "urbangng.report", "urbangng.batch", "urbangng"),
]


@dataclass(frozen=True)
class Import:
    importer: str
    target: str  # an urbangng module
    name: str | None  # the name taken from it (``from target import name``), if any
    where: str  # "module", "function" or "typing"
    line: int

    def __str__(self) -> str:
        what = f"{self.target}.{self.name}" if self.name else self.target
        return f"{self.importer} (line {self.line}, {self.where} level) imports {what}"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES: dict[str, Path] = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def is_private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = dotted(node.value)
        return None if base is None else f"{base}.{node.attr}"
    return None


class Collector(ast.NodeVisitor):
    """The urbangng imports of one module, and the private attributes it reads from modules it imported."""

    def __init__(self, module: str) -> None:
        self.module = module
        self.package = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
        self.imports: list[Import] = []
        self.aliases: dict[str, str] = {}  # local name -> the urbangng module it is bound to
        self.attributes: list[tuple[str, str, int]] = []  # (module, private attribute, line)
        self._where = ["module"]

    def _add(self, target: str, name: str | None, line: int) -> None:
        self.imports.append(Import(self.module, target, name, self._where[-1], line))

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            if alias.name.split(".")[0] == "urbangng":
                self._add(alias.name, None, node.lineno)
                if alias.asname:
                    self.aliases[alias.asname] = alias.name
                else:
                    self.aliases.setdefault("urbangng", "urbangng")

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if node.level:
            base = self.package.split(".")[: len(self.package.split(".")) - node.level + 1]
            source = ".".join(base + ([node.module] if node.module else []))
        else:
            source = node.module or ""
        if source.split(".")[0] != "urbangng":
            return
        for alias in node.names:
            sub = f"{source}.{alias.name}"
            if sub in MODULES:  # from package import submodule
                self._add(sub, None, node.lineno)
                self.aliases[alias.asname or alias.name] = sub
            else:
                self._add(source, alias.name, node.lineno)

    def _within(self, where: str, nodes: list[ast.AST]) -> None:
        self._where.append(where)
        for node in nodes:
            self.visit(node)
        self._where.pop()

    def visit_FunctionDef(self, node: ast.FunctionDef) -> None:
        self._within("function", list(ast.iter_child_nodes(node)))

    visit_AsyncFunctionDef = visit_FunctionDef  # type: ignore[assignment]
    visit_Lambda = visit_FunctionDef  # type: ignore[assignment]

    def visit_If(self, node: ast.If) -> None:
        if is_type_checking(node.test):
            self._within("typing", node.body)
            for child in node.orelse:
                self.visit(child)
        else:
            self.generic_visit(node)

    def visit_Attribute(self, node: ast.Attribute) -> None:
        if is_private(node.attr):
            base = dotted(node.value)
            if base is not None:
                head, _, rest = base.partition(".")
                if head in self.aliases:
                    self.attributes.append((".".join([self.aliases[head]] + ([rest] if rest else [])), node.attr,
                                            node.lineno))
        self.generic_visit(node)


def collect(module: str) -> Collector:
    collector = Collector(module)
    collector.visit(ast.parse(MODULES[module].read_text(encoding="utf-8"), filename=str(MODULES[module])))
    return collector


COLLECTED = {m: collect(m) for m in MODULES}
IMPORTS = [imp for c in COLLECTED.values() for imp in c.imports]


def layer_of(module: str) -> int:
    best = None
    for index, names in enumerate(LAYERS):
        for name in names:
            if (module == name or module.startswith(name + ".")) and (best is None or len(name) > len(best[1])):
                best = (index, name)
    assert best is not None, f"{module} is in no layer of LAYERS: place it there"
    return best[0]


def private_part(target: str) -> str | None:
    """The package whose private module ``target`` is or is in: urbangng.domains for urbangng.domains._links."""
    parts = target.split(".")
    for i, part in enumerate(parts):
        if is_private(part):
            return ".".join(parts[:i])
    return None


# ------------------------------------------------------------------------ tests
def test_every_module_is_parsed_and_placed_in_a_layer():
    assert "urbangng.mesh" in MODULES and "urbangng.domains.density" in MODULES
    listed = [name for names in LAYERS for name in names]
    assert len(listed) == len(set(listed)), "a name is in two layers"
    for module in MODULES:
        layer_of(module)


def test_imports_name_modules_that_exist():
    missing = [str(imp) for imp in IMPORTS if imp.target not in MODULES]
    assert not missing, "imports of no urbangng module:\n" + "\n".join(missing)


def test_no_import_cycle_at_module_level():
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for imp in IMPORTS:
        if imp.where == "module" and imp.target in MODULES:
            graph[imp.importer].add(imp.target)
    # Tarjan's strongly connected components: a cycle is a component of two or more modules, or a self-import.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(m: str) -> None:
        index[m] = low[m] = len(index)
        stack.append(m)
        for n in graph[m]:
            if n not in index:
                visit(n)
                low[m] = min(low[m], low[n])
            elif n in stack:
                low[m] = min(low[m], index[n])
        if low[m] == index[m]:
            component = []
            while True:
                n = stack.pop()
                component.append(n)
                if n == m:
                    break
            if len(component) > 1 or m in graph[m]:
                cycles.append(sorted(component))

    for m in sorted(graph):
        if m not in index:
            visit(m)
    assert not cycles, f"module-level import cycles: {cycles}"


def test_no_module_imports_a_later_layer():
    # Imports in functions count too: they run. Imports under TYPE_CHECKING do not: they are annotations
    # (plot.plot_simplification is annotated with the Simplification it draws, duck-typed at run time).
    upward = [f"{imp} (layer {layer_of(imp.importer)} -> {layer_of(imp.target)})" for imp in IMPORTS
              if imp.where != "typing" and imp.target in MODULES and layer_of(imp.target) > layer_of(imp.importer)]
    assert not upward, "imports of a later layer:\n" + "\n".join(upward)


def private_uses() -> set[tuple[str, str]]:
    """(importer, module.name) for every private module or name one module takes from another."""
    found = set()
    for c in COLLECTED.values():
        taken = [(imp.target, imp.name) for imp in c.imports] + [(m, a) for m, a, _ in c.attributes]
        for target, name in taken:
            full = f"{target}.{name}" if name else target
            if name and f"{target}.{name}" in MODULES:
                target, name = full, None  # urbangng.gng._kernels read as an attribute of urbangng.gng
            owner = private_part(target)
            # A private module is its package's own: any module inside that package may import it
            # (urbangng._errors for all of urbangng, urbangng.domains._catchments for urbangng.domains.*).
            if owner is not None and not (c.module == owner or c.module.startswith(owner + ".")):
                found.add((c.module, full))
            if name and is_private(name) and target != c.module:
                found.add((c.module, full))
    return found


def test_no_private_name_is_imported_from_another_module():
    found = private_uses()
    assert not found, "private names used across modules; make them public in one place:\n" + "\n".join(
        f"{importer} uses {name}" for importer, name in sorted(found))


def test_the_checks_see_what_they_must_refuse():
    src = ("from urbangng.plot import _axes\nimport urbangng.layers as layers\nlayers._weights\n"
           "from urbangng.domains import _links\n")
    tree = Collector("urbangng.mesh")
    tree.visit(ast.parse(src))
    assert [(i.target, i.name) for i in tree.imports] == [
        ("urbangng.plot", "_axes"), ("urbangng.layers", None), ("urbangng.domains._links", None)]
    assert tree.attributes == [("urbangng.layers", "_weights", 3)]
    assert private_part("urbangng.domains._links") == "urbangng.domains" and private_part("urbangng.mesh") is None
    assert layer_of("urbangng.loaders.meshes") == layer_of("urbangng.mesh") > layer_of("urbangng.loaders.roads")


def test_importing_the_package_loads_no_numerical_library():
    code = ("import sys, urbangng, urbangng.domains\n"
            "heavy = sorted({'numpy', 'scipy', 'pandas', 'geopandas', 'shapely', 'numba'} & set(sys.modules))\n"
            "assert not heavy, heavy\n"
            "from urbangng import simplify, TriangleMesh, NotFittedError, metrics\n"
            "assert callable(simplify) and 'numpy' in sys.modules\n"
            "import urbangng.simplification as s, urbangng.reconstruction as r\n"
            "assert s.simplify is simplify and r.reconstruct is urbangng.reconstruct\n"
            "assert set(urbangng.__all__) <= set(dir(urbangng))\n")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=PACKAGE.parent)


def test_every_public_name_is_lazily_importable():
    code = ("import urbangng, urbangng.domains\n"
            "for pkg in (urbangng, urbangng.domains):\n"
            "    missing = [n for n in pkg.__all__ if getattr(pkg, n, None) is None]\n"
            "    assert not missing, missing\n"
            "    assert set(pkg.__all__) - {'__version__'} == set(pkg._LAZY), pkg.__name__\n")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=PACKAGE.parent)
