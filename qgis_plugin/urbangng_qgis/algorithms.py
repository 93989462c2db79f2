"""Processing algorithms built from urbangng's registry, each running the urbangng command.

Each registry entry becomes one algorithm: its input (a layer of the project or a file, read as the kind
chosen from a list), each of its parameters as the matching Processing parameter (numbers, switches, lists
of choices, layers for the parameters that name one; GNG2D's among the advanced ones), a seed and the
GeoPackage to write. A run is one ``urbangng <analysis> ... -o OUTPUT`` process: its log lines go to the
algorithm's log, Cancel stops it (urbangng removes its temporary files on SIGTERM, so nothing is left
half-written), and the layers it wrote are loaded into the project with the styles the GeoPackage carries.
"""

import json
import re
import subprocess
import threading
import time

from qgis.core import (
    QgsProcessing,
    QgsProcessingAlgorithm,
    QgsProcessingContext,
    QgsProcessingException,
    QgsProcessingParameterBoolean,
    QgsProcessingParameterDefinition,
    QgsProcessingParameterEnum,
    QgsProcessingParameterFeatureSource,
    QgsProcessingParameterFile,
    QgsProcessingParameterFileDestination,
    QgsProcessingParameterNumber,
    QgsProcessingParameterString,
)

from .command import command, install_hint

#: The formats urbangng reads from a path as they are; any other source (a memory layer, a database) is
#: written to a temporary GeoPackage first.
_READABLE = ["gpkg", "shp", "geojson", "json", "gml", "fgb", "parquet", "pbf", "osm", "bz2"]
_OSM = re.compile(r"\.osm(\.pbf|\.bz2)?$|\.pbf$", re.IGNORECASE)
#: urbangng's log line that names the layers a run wrote.
_WROTE = re.compile(r"urbangng: wrote layers (.+) to ")
#: A switch whose default is "decide from the data" (gi_star: when esda is installed): its choices.
_AUTO_BOOL = ["auto", "yes", "no"]
#: Where each of urbangng's stages lies on the progress bar, in per cent (its --progress json lines name them).
#: A case study's bar is shared out among its analyses, one share each.
_STAGES = {"read": (0, 8), "mesh": (8, 20), "initial nodes": (20, 24), "training": (24, 78), "polish": (78, 86),
           "reconstruction": (86, 90), "report": (90, 95), "write": (95, 99), "summary": (95, 99)}


class _Progress:
    """urbangng's progress lines (``--progress json``) onto a Processing feedback: its bar and its stage text.

    The bar never moves back: a planning use that trains again (Wi-Fi tries one count after another) stays
    where the first training brought it until a later stage passes it.
    """

    def __init__(self, feedback):
        self.feedback = feedback
        self.case = None  # (analyses done, analyses) of a case study

    def take(self, line):
        """Show ``line`` if it is a progress line; True if it was one (it then stays out of the log)."""
        if not line.startswith('{"stage"'):
            return False
        try:
            event = json.loads(line)
        except ValueError:
            return False
        stage, done, total = event["stage"], event["done"], max(event["total"], 1)
        if event["event"] == "start":
            self.feedback.setProgressText(f"urbangng: {stage}")
        if stage == "case study":
            self.case = (done, total)
            self._show(100.0 * done / total)
        elif stage in _STAGES:
            low, high = _STAGES[stage]
            value = low + (high - low) * done / total
            if self.case is not None and stage not in ("report", "write"):
                value = 100.0 * (self.case[0] + value / 100.0) / self.case[1]
            self._show(value)
        return True

    def _show(self, value):
        self.feedback.setProgress(max(self.feedback.progress(), min(99.0, value)))


def _label(name):
    return name.replace("_", " ").capitalize()


def _first_sentence(text):
    match = re.search(r"(?<=[a-z0-9)\]'`])[.;](\s|$)", text)
    return text[: match.start() + 1] if match else text


def _choices(p):
    return p["choices"] + (["none"] if p["nullable"] else [])


def _definition(p, spec):
    """The Processing parameter of registry parameter ``p`` (a dict of ``urbangng registry``)."""
    # A default that depends on the input's kind (density weighs parcels by area_m2) is left to the run.
    per_kind = any(p["name"] in d for d in spec["kind_defaults"].values())
    default = None if per_kind else p["default"]
    name, label = p["name"], _label(p["name"])
    if p["reference"]:
        d = QgsProcessingParameterFeatureSource(name, label, [QgsProcessing.TypeVectorAnyGeometry], optional=True)
    elif p["type"] == "bool" and default is None:
        d = QgsProcessingParameterEnum(name, label, options=_AUTO_BOOL, defaultValue=0, optional=True)
    elif p["type"] == "bool":
        d = QgsProcessingParameterBoolean(name, label, defaultValue=bool(default), optional=True)
    elif p["type"] in ("int", "float") and not p["choices"]:
        kind = QgsProcessingParameterNumber.Integer if p["type"] == "int" else QgsProcessingParameterNumber.Double
        d = QgsProcessingParameterNumber(name, label, type=kind, defaultValue=default,
                                         optional=not (p["required"] and default is None))
        if p["low"] is not None:
            d.setMinimum(p["low"])
        if p["high"] is not None:
            d.setMaximum(p["high"])
    elif p["type"] == "str" and p["choices"]:
        options = _choices(p)
        index = options.index(default if default is not None else "none") if (
            default if default is not None else "none") in options else None
        d = QgsProcessingParameterEnum(name, label, options=options, defaultValue=index, optional=True)
    else:  # text, and a number that also takes words (tiles: auto or N)
        d = QgsProcessingParameterString(name, label, defaultValue=None if default is None else str(default),
                                         optional=True)
    d.setHelp(_first_sentence(p["help"]))
    if p["group"] == "gng":
        d.setFlags(d.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
    return d


#: Whether this QGIS session has made sure urbangng's kernels are compiled (``urbangng warm --if-needed``).
_WARM = []


def _warm(feedback):
    """Once per session: compile urbangng's kernels if an install or upgrade left them uncompiled."""
    if _WARM:
        return
    _run(["warm", "--if-needed"], feedback, "urbangng warm", warm=False)
    feedback.setProgress(0)
    _WARM.append(True)


def _run(args, feedback, what, warm=True):
    """Run the urbangng command ``args``, its log into ``feedback``; stop it on Cancel.

    Returns its standard output's lines and the layers it wrote (from its log line "wrote layers ... to ...").
    """
    found = command()
    if found is None:
        raise QgsProcessingException(f"no urbangng command found. {install_hint()}")
    if warm:
        _warm(feedback)
    feedback.pushCommandInfo(" ".join([found, *args]))
    proc = subprocess.Popen([found, *args, "--progress", "json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    errors, out = [], []
    progress = _Progress(feedback)

    def relay(stream, into, show):
        for line in stream:
            line = line.rstrip("\n")
            if stream is proc.stderr and progress.take(line):
                continue
            into.append(line)
            if show:
                feedback.pushInfo(line)

    readers = [threading.Thread(target=relay, args=(proc.stderr, errors, True), daemon=True),
               threading.Thread(target=relay, args=(proc.stdout, out, True), daemon=True)]
    for reader in readers:
        reader.start()
    while proc.poll() is None:
        if feedback.isCanceled():
            proc.terminate()  # SIGTERM: urbangng removes its temporary files and leaves every output whole
            proc.wait(timeout=60)
            raise QgsProcessingException(f"{what} canceled; no output was left half-written")
        time.sleep(0.2)
    for reader in readers:
        reader.join(timeout=10)
    if proc.returncode != 0:
        said = [line for line in errors if line.startswith("urbangng: error:")]
        raise QgsProcessingException(said[-1] if said else "\n".join(errors[-5:]) or
                                     f"urbangng ended with status {proc.returncode}")
    wrote = [m.group(1) for m in map(_WROTE.match, errors) if m]
    return out, [name.strip() for line in wrote for name in line.split(",")]


def _load_layers(gpkg, context, names=None):
    """Load ``gpkg``'s spatial layers named ``names`` (all: None) into the project when the algorithm ends.

    Only the layers the run wrote: the GeoPackage may be a project file with layers of its own. QGIS applies
    the style each carries.
    """
    from osgeo import ogr

    source = ogr.Open(gpkg)
    found = [source.GetLayer(i) for i in range(source.GetLayerCount())]
    spatial = [layer.GetName() for layer in found if layer.GetGeomType() != ogr.wkbNone]
    source = None
    for name in spatial if names is None else [n for n in spatial if n in names]:
        context.addLayerToLoadOnCompletion(f"{gpkg}|layername={name}",
                                           QgsProcessingContext.LayerDetails(name, context.project(), name))
    return spatial


class AnalysisAlgorithm(QgsProcessingAlgorithm):
    """One planning use of urbangng, as its registry describes it."""

    INPUT, KIND, SEED, OUTPUT = "INPUT", "KIND", "SEED", "OUTPUT"

    #: Input parameters a Processing form leaves to QGIS: the layer is chosen with the source, and QGIS knows its CRS.
    _FROM_QGIS = ("layer", "assume_crs", "check_crs")

    def __init__(self, name, spec, kinds, inputs=()):
        super().__init__()
        self._name, self._spec, self._kinds = name, spec, kinds
        # How the input is read (a national layer's own column names, a .dbf's encoding), among the advanced ones.
        self._inputs = [p for p in inputs if p["name"] not in self._FROM_QGIS]

    def name(self):
        return self._name

    def displayName(self):  # noqa: N802 - QGIS's name
        return self._name.capitalize()

    def group(self):
        return "Meshes" if self._name in ("mesh", "simplify") else "Planning uses"

    def groupId(self):  # noqa: N802 - QGIS's name
        return "meshes" if self._name in ("mesh", "simplify") else "planning"

    def shortHelpString(self):  # noqa: N802 - QGIS's name
        title = self._spec["title"]
        lines = [title[:1].upper() + title[1:] + "."]
        lines += [f"<b>{p['name']}</b>: {_first_sentence(p['help'])}" for p in self._spec["parameters"]
                  if p["help"] and p["group"] != "gng"]
        return "<br>".join(lines)

    def createInstance(self):  # noqa: N802 - QGIS's name
        return AnalysisAlgorithm(self._name, self._spec, self._kinds, self._inputs)

    def initAlgorithm(self, config=None):  # noqa: N802 - QGIS's name
        self.addParameter(QgsProcessingParameterFeatureSource(self.INPUT, "Input layer or file",
                                                              [QgsProcessing.TypeVectorAnyGeometry]))
        kinds = self._spec["kinds"]
        kind = QgsProcessingParameterEnum(self.KIND, "Read the input as", options=["auto", *kinds], defaultValue=0)
        kind.setHelp(f"auto: {kinds[0]} (an OpenStreetMap extract: buildings, or roads); "
                     + "; ".join(f"{k}: {self._kinds[k]}" for k in kinds))
        self.addParameter(kind)
        for p in self._spec["parameters"]:
            self.addParameter(_definition(p, self._spec))
        for p in self._inputs:
            d = _definition({**p, "default": None if p["nullable"] else p["default"]}, self._spec)
            d.setFlags(d.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
            self.addParameter(d)
        self.addParameter(QgsProcessingParameterNumber(self.SEED, "Seed (the same seed, the same output)",
                                                       type=QgsProcessingParameterNumber.Integer, defaultValue=0,
                                                       minValue=0))
        self.addParameter(QgsProcessingParameterFileDestination(self.OUTPUT, "GeoPackage to write",
                                                                "GeoPackage (*.gpkg)"))

    def _source(self, parameters, name, context, feedback):
        """A layer parameter as urbangng reads it: a path, and the layer's name in it (None for an OSM extract)."""
        path, layer = self.parameterAsCompatibleSourceLayerPathAndLayerName(parameters, name, context, _READABLE,
                                                                            "gpkg", feedback)
        return path, (None if not layer or _OSM.search(path) else layer)

    def _arguments(self, parameters, context, feedback):
        """The command line of the run: the input, its kind and layer, every parameter given, the output."""
        path, layer = self._source(parameters, self.INPUT, context, feedback)
        args = [self._name, path]
        chosen = self.parameterAsEnum(parameters, self.KIND, context)
        if chosen:
            args += ["--kind", self._spec["kinds"][chosen - 1]]
        if layer:
            args += ["--layer", layer]
        inputs = {p["name"] for p in self._inputs}
        for p in [*self._spec["parameters"], *self._inputs]:
            name, flag = p["name"], p["flag"]
            if parameters.get(name) is None:
                continue
            if name in inputs and parameters.get(name) == p["default"]:
                continue  # left as it is: the input kind's own default (a buildings option means nothing else)
            if p["reference"]:
                ref_path, ref_layer = self._source(parameters, name, context, feedback)
                args += [flag, ref_path] + ([f"{flag}-layer", ref_layer] if ref_layer else [])
            elif p["type"] == "bool" and p["default"] is None:
                choice = _AUTO_BOOL[self.parameterAsEnum(parameters, name, context)]
                args += [] if choice == "auto" else [flag if choice == "yes" else "--no-" + flag[2:]]
            elif p["type"] == "bool":
                args += [flag if self.parameterAsBool(parameters, name, context) else "--no-" + flag[2:]]
            elif p["type"] == "int" and not p["choices"]:
                args += [flag, str(self.parameterAsInt(parameters, name, context))]
            elif p["type"] == "float":
                args += [flag, repr(self.parameterAsDouble(parameters, name, context))]
            elif p["type"] == "str" and p["choices"]:
                args += [flag, _choices(p)[self.parameterAsEnum(parameters, name, context)]]
            else:
                text = self.parameterAsString(parameters, name, context).strip()
                args += [flag, text] if text else []
        output = self.parameterAsFileOutput(parameters, self.OUTPUT, context)
        args += ["-o", output, "--seed", str(self.parameterAsInt(parameters, self.SEED, context)), "--overwrite"]
        return args, output

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802 - QGIS's name
        args, output = self._arguments(parameters, context, feedback)
        _, wrote = _run(args, feedback, f"urbangng {self._name}")
        _load_layers(output, context, wrote)
        feedback.setProgress(100)
        return {self.OUTPUT: output}


class CaseStudyAlgorithm(QgsProcessingAlgorithm):
    """A case study (TOML): every analysis into its GeoPackage, an HTML report beside it."""

    CASE, OVERWRITE, OUTPUT, REPORT = "CASE", "OVERWRITE", "OUTPUT", "REPORT"

    def name(self):
        return "case_study"

    def displayName(self):  # noqa: N802 - QGIS's name
        return "Case study"

    def group(self):
        return "Case studies"

    def groupId(self):  # noqa: N802 - QGIS's name
        return "case_studies"

    def shortHelpString(self):  # noqa: N802 - QGIS's name
        return ("Runs every analysis of a case file (TOML) into the GeoPackage it names, with an HTML report and "
                "the resolved case beside it, and loads the layers.")

    def createInstance(self):  # noqa: N802 - QGIS's name
        return CaseStudyAlgorithm()

    def initAlgorithm(self, config=None):  # noqa: N802 - QGIS's name
        self.addParameter(QgsProcessingParameterFile(self.CASE, "Case file", extension="toml"))
        self.addParameter(QgsProcessingParameterBoolean(self.OVERWRITE, "Replace the outputs of an earlier run",
                                                        defaultValue=False))

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802 - QGIS's name
        args = ["run", self.parameterAsFile(parameters, self.CASE, context)]
        if self.parameterAsBool(parameters, self.OVERWRITE, context):
            args.append("--overwrite")
        out, wrote = _run(args, feedback, "urbangng run")
        written = next(line for line in out if line.startswith("written:"))
        gpkg, report = [p.strip() for p in written.split(":", 1)[1].split(",")][:2]
        _load_layers(gpkg, context, wrote)
        return {self.OUTPUT: gpkg, self.REPORT: report}
