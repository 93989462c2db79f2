"""The package's imports keep its layers: no circle over any import, no import of a later layer, no private name shared.

Every module of ``urbangng`` is parsed with :mod:`ast`, never imported, and
every reference to another urbangng module is an edge: an import at module
level (run when the module is imported), in a function (run when it is
called), under ``if TYPE_CHECKING:`` (read by type checkers), and a string
that names a module (``"urbangng.mesh.triangles"``, ``"urbangng.x:name"``: a
lazy name, a moved module's new path), which a loader follows at run time.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "urbangng"

#: The layers, lowest first: one module or one folder each, in the order the data flows (docs/architecture.md).
#: A module may import its own layer and the layers below it, never one above; inside a layer, no circle.
LAYERS: list[str] = [
    "urbangng._errors",  # one exception family
    "urbangng._lazy",  # lazy public names and moved modules' old paths
    "urbangng.datasets",  # the bundled city samples
    "urbangng._support",  # validation, feedback, weights, points, resources, signals, safe files, cluster, version
    # The output toolkit takes plain GeoDataFrames, arrays and duck-typed results (protocols), and imports no
    # stage of the pipeline: every stage's result reaches it when called (to_file, plot, explore), as geopandas'
    # GeoDataFrame reaches io/file.py. Were it above the pipeline, each of those calls would run upwards.
    "urbangng.output",
    "urbangng.results",  # the results' protocol (to_gdfs, to_file, explore)
    "urbangng.loaders",
    "urbangng.mesh",
    "urbangng.gng",
    "urbangng.reconstruction",
    "urbangng.metrics",  # duck-typed: it measures a Simplification without importing it
    "urbangng.simplification",
    "urbangng.regions",  # a region simplified on the workers, tile by tile
    "urbangng.domains",
    "urbangng.analyses",  # one module per planning use, and the registry of them
    "urbangng.faces",
    "urbangng",  # the public facade: every public name, imported on first use
]

#: A string that names an urbangng module, alone or as ``"module:name"`` (``"urbangng"`` alone is the logger's
#: and the distribution's name).
MODULE_TEXT = re.compile(r"^(urbangng(?:\.\w+)+)(?::\w+)?$")


@dataclass(frozen=True)
class Import:
    importer: str
    target: str  # an urbangng module
    name: str | None  # the name taken from it (``from target import name``), if any
    where: str  # "module", "function", "typing" or "reference" (a string naming the module)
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

    def visit_Constant(self, node: ast.Constant) -> None:
        if isinstance(node.value, str):
            found = MODULE_TEXT.match(node.value)
            if found and found.group(1) in MODULES and found.group(1) != self.module:
                self._where.append("reference")
                self._add(found.group(1), None, node.lineno)
                self._where.pop()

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
    """The index in LAYERS of the longest name listed that is ``module`` or a package holding it."""
    found = [(len(name), index) for index, name in enumerate(LAYERS) if module == name or module.startswith(name + ".")]
    assert found, f"{module} is in no layer of LAYERS: place it there"
    return max(found)[1]


def private_part(target: str) -> str | None:
    """The package whose private module ``target`` is or is in: urbangng.domains for urbangng.domains._links."""
    parts = target.split(".")
    for i, part in enumerate(parts):
        if is_private(part):
            return ".".join(parts[:i])
    return None


# ------------------------------------------------------------------------ tests
def test_every_module_is_parsed_and_placed_in_a_layer():
    assert "urbangng.mesh.triangles" in MODULES and "urbangng.domains.density" in MODULES
    assert len(LAYERS) == len(set(LAYERS)), "a name is in two layers"
    for name in LAYERS:
        assert name in MODULES, f"{name} of LAYERS is no module or folder of urbangng"
    for module in MODULES:
        layer_of(module)


def test_imports_name_modules_that_exist():
    missing = [str(imp) for imp in IMPORTS if imp.target not in MODULES]
    assert not missing, "imports of no urbangng module:\n" + "\n".join(missing)


def circles(imports: list[Import]) -> list[list[str]]:
    """The import circles: Tarjan's strongly connected components of two or more modules, or a self-import."""
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for imp in imports:
        if imp.target in MODULES and imp.target != imp.importer:
            graph[imp.importer].add(imp.target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(m: str) -> None:
        index[m] = low[m] = len(index)
        stack.append(m)
        for n in sorted(graph[m]):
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
            if len(component) > 1:
                found.append(sorted(component))

    for m in sorted(graph):
        if m not in index:
            visit(m)
    return found


def _package_of(module: str) -> str:
    return module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]


def _edges_that_count() -> list[Import]:
    """Every edge but a package's ``__init__`` naming its own modules (its lazy names: a folder's front door)."""
    return [imp for imp in IMPORTS
            if not (MODULES[imp.importer].name == "__init__.py" and imp.target.startswith(imp.importer + "."))]


def test_no_import_circle_over_any_import():
    found = circles(_edges_that_count())
    assert not found, "import circles (module level, in functions, TYPE_CHECKING and module names alike):\n" + \
        "\n".join(" <-> ".join(c) for c in found)


def test_no_module_imports_a_later_layer():
    upward = [f"{imp} (layer {LAYERS[layer_of(imp.importer)]} -> {LAYERS[layer_of(imp.target)]})"
              for imp in IMPORTS if imp.target in MODULES and layer_of(imp.target) > layer_of(imp.importer)
              and imp.importer != "urbangng"]
    assert not upward, "imports of a later layer:\n" + "\n".join(upward)


def test_the_registry_s_references_are_edges():
    """Each planning use's entry reaches its domain: the registry is part of the graph the checks see."""
    edges = {(imp.importer, imp.target) for imp in IMPORTS}
    for use, domain in (("density", "density"), ("acupuncture", "acupuncture"), ("bikepaths", "bikepaths"),
                        ("wifi", "wifi")):
        assert (f"urbangng.analyses.{use}", f"urbangng.domains.{domain}") in edges
    assert ("urbangng.analyses.registry", "urbangng.analyses.wifi") in edges
    assert not any(":" in node.value for node in ast.walk(ast.parse(MODULES["urbangng.analyses.registry"]
                                                                    .read_text(encoding="utf-8")))
                   if isinstance(node, ast.Constant) and isinstance(node.value, str)
                   and MODULE_TEXT.match(node.value)), "the registry names its functions by string again"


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
    src = ("from urbangng.output.plot import _axes\nimport urbangng.mesh.layers as layers\nlayers._weights\n"
           "from urbangng.domains import _links\n")
    tree = Collector("urbangng.mesh.triangles")
    tree.visit(ast.parse(src))
    assert [(i.target, i.name) for i in tree.imports] == [
        ("urbangng.output.plot", "_axes"), ("urbangng.mesh.layers", None), ("urbangng.domains._links", None)]
    assert tree.attributes == [("urbangng.mesh.layers", "_weights", 3)]
    assert private_part("urbangng.domains._links") == "urbangng.domains"
    assert private_part("urbangng.mesh.triangles") is None
    assert layer_of("urbangng.mesh.stored") == layer_of("urbangng.mesh.triangles") > layer_of("urbangng.loaders.roads")
    strings = Collector("urbangng.analyses.wifi")
    strings.visit(ast.parse("def f():\n    import urbangng.faces.cli\nx = 'urbangng.faces.batch:run_batch'\n"
                            "if TYPE_CHECKING:\n    from urbangng.faces.report import report_html\n"))
    assert [(i.target, i.where) for i in strings.imports] == [
        ("urbangng.faces.cli", "function"), ("urbangng.faces.batch", "reference"), ("urbangng.faces.report", "typing")]
    knot = [Import("urbangng.mesh.triangles", "urbangng.mesh.layers", None, "function", 1),
            Import("urbangng.mesh.layers", "urbangng.mesh.triangles", None, "typing", 2)]
    assert circles(knot) == [["urbangng.mesh.layers", "urbangng.mesh.triangles"]]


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
            "    assert set(pkg.__all__) == set(pkg._LAZY), pkg.__name__\n"
            "assert urbangng.__version__ != '0.0.0+unknown'  # read from the installed package's metadata\n")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=PACKAGE.parent)


def test_no_module_is_longer_than_600_lines_and_the_top_level_holds_at_most_10():
    long = {m: n for m, path in MODULES.items() if (n := len(path.read_text(encoding="utf-8").splitlines())) > 600}
    assert not long, f"modules over 600 lines, to split along their seams: {long}"
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(top) <= 10, f"{len(top)} modules at the package's top level: {top}"


def test_every_planning_use_lives_in_its_domain_module_and_its_analysis_module():
    """An entry's runner, summary lines and findings are its analysis module's; its functions its domain's."""
    from urbangng.analyses.registry import ANALYSES

    uses = {"mesh": "mesh", "simplify": "simplification", "density": "density", "hotspots": "acupuncture",
            "bikepaths": "bikepaths", "wifi": "wifi"}
    assert set(ANALYSES) == set(uses)
    for name, module in uses.items():
        entry, home = ANALYSES[name], f"urbangng.analyses.{module}"
        for part in (entry.library, entry.summary, entry.findings, entry.layers):
            assert part.__module__ == home, (name, part)
        assert entry.key_metrics, name
        functions = entry.functions()
        assert functions and all(callable(f) for f in functions + entry.checks())
        if module not in ("mesh", "simplification"):
            assert functions[0].__module__ == f"urbangng.domains.{module}", name


def test_a_planning_use_brings_the_words_and_styles_of_its_own_layers_and_measures():
    """Its analysis module names and explains its measures and layers, its domain module styles and labels them.

    Nothing of a use is in the output's tables (adding a use touches no other file), and each is
    there once the use's modules are imported.
    """
    import importlib

    from urbangng.analyses.registry import ANALYSES
    from urbangng.output import labels, styles

    uses = {"density": "density", "hotspots": "acupuncture", "bikepaths": "bikepaths", "wifi": "wifi"}
    pipeline = subprocess.run(  # the output's tables before any use is imported
        [sys.executable, "-c", "from urbangng.output import labels, styles\n"
         "print(sorted(labels.MEASURES), sorted(labels.LAYERS), sorted(labels.FIELDS), sorted(styles.RULES))"],
        capture_output=True, text=True, check=True, cwd=PACKAGE.parent).stdout
    for name, module in uses.items():
        entry = ANALYSES[name]
        analysis = importlib.import_module(f"urbangng.analyses.{module}")
        domain = importlib.import_module(f"urbangng.domains.{module}")
        every_layer = {layer for p in ({}, {"baselines": True, "gi_star": True}, {"baselines": True, "link": "mst"})
                       for layer in entry.layers(p)}
        assert every_layer <= set(analysis.LAYERS), (name, every_layer - set(analysis.LAYERS))
        assert every_layer <= set(domain.STYLES), (name, every_layer - set(domain.STYLES))
        assert set(entry.key_metrics) - set(labels.MEASURES) == set(), name
        assert analysis.MEASURES and domain.FIELDS, name
        for table, own in ((labels.MEASURES, analysis.MEASURES), (labels.LAYERS, analysis.LAYERS),
                           (labels.FIELDS, domain.FIELDS), (styles.RULES, domain.STYLES)):
            assert all(table[k] == v for k, v in own.items()), name  # added where the output looks
        for own in (analysis.MEASURES, analysis.LAYERS, domain.FIELDS, domain.STYLES):
            assert not any(repr(k) in pipeline for k in own), (name, [k for k in own if repr(k) in pipeline])


def test_every_moved_module_still_imports_at_its_old_path_as_the_same_module():
    code = ("import importlib, pickle, warnings, urbangng\n"
            "for old, new in urbangng._MOVED.items():\n"
            "    with warnings.catch_warnings(record=True) as caught:\n"
            "        warnings.simplefilter('always')\n"
            "        module = importlib.import_module(old)\n"
            "    said = [str(w.message) for w in caught if issubclass(w.category, DeprecationWarning)]\n"
            "    assert any(old in text and 'moved to' in text for text in said), old\n"
            "    if isinstance(new, str):\n"
            "        assert module is importlib.import_module(new) and module.__spec__.name == new, old\n"
            "        importlib.reload(module)  # finds its code at its new path\n"
            "from urbangng.cli import main\n"
            "from urbangng.export import write_layers\n"
            "assert write_layers is urbangng.write_layers and main.__module__ == 'urbangng.faces.cli'\n"
            # Names that moved out of a module that stayed, and the summary lines and findings that moved to
            # each use's module, are still found at their old paths.
            "from urbangng.findings import Findings, density_findings, place\n"
            "from urbangng.summaries import quality_lines, wifi_lines\n"
            "from urbangng.loaders.buildings import BuildingSources, building_sources\n"
            "from urbangng.safefiles import Terminated, signals_as_exceptions, query_on_every_core\n"
            "from urbangng.domains.acupuncture import GI_ALPHA, GI_MAX_CELLS\n"
            "from urbangng.domains.bikepaths import BIKE_COST\n"
            "from urbangng.gng.estimator import MAX_LLOYD_ITER\n"
            "assert density_findings.__module__ == 'urbangng.analyses.density'\n"
            "assert pickle.loads(pickle.dumps(BuildingSources)) is BuildingSources\n")
    subprocess.run([sys.executable, "-W", "ignore::DeprecationWarning", "-c", code], check=True, cwd=PACKAGE.parent)
    # python -m with an old path runs the module at its new one.
    done = subprocess.run([sys.executable, "-W", "ignore::DeprecationWarning", "-m", "urbangng.cli", "--version"],
                          capture_output=True, text=True, check=True, cwd=PACKAGE.parent)
    assert done.stdout.startswith("urbangng ")


def test_every_public_name_of_the_package_imports():
    import urbangng

    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        for name in urbangng.__all__:
            assert getattr(urbangng, name) is not None, name
