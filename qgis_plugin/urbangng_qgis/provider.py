"""The "urbangng" Processing provider: one algorithm per entry of urbangng's analysis registry, and case studies.

urbangng runs as a command (``urbangng``) of its own Python environment, out of QGIS's process: QGIS's
Python would load the GEOS library that QGIS links next to the one shapely brings, and their calls mix (a
Voronoi diagram of 5 points came out as 8 polygons). The provider reads the registry from the command
(``urbangng registry``, JSON), so that every form is built from it and nothing is written twice.
"""

import json
import subprocess

from qgis.core import Qgis, QgsMessageLog, QgsProcessingProvider

from .command import SETTING, command, install_hint


def registry():
    """The registry as the command describes it, or None (and a message in the log) when it cannot be run."""
    found = command()
    if not found:
        QgsMessageLog.logMessage(f"no urbangng command found. {install_hint()}", "urbangng", Qgis.Warning)
        return None
    try:
        proc = subprocess.run([found, "registry"], capture_output=True, text=True, timeout=300)
        return json.loads(proc.stdout)
    except (OSError, subprocess.TimeoutExpired, ValueError) as exc:
        QgsMessageLog.logMessage(f"{found} registry failed ({exc}). {install_hint()}", "urbangng", Qgis.Warning)
        return None


class UrbanGNGProvider(QgsProcessingProvider):
    """Processing provider ``urbangng``: ``urbangng:density``, ``urbangng:wifi``, ..., ``urbangng:case_study``."""

    def id(self):
        return "urbangng"

    def name(self):
        return "urbangng"

    def longName(self):  # noqa: N802 - QGIS's name
        return "urbangng: GNG2D for urban planning"

    def load(self):
        """Add the provider's setting (the urbangng command) to Processing's options, then the algorithms."""
        try:
            from processing.core.ProcessingConfig import ProcessingConfig, Setting
        except ImportError:
            return super().load()
        ProcessingConfig.addSetting(Setting(self.name(), SETTING, "urbangng command (of its own Python "
                                            "environment; empty: urbangng on the PATH)", "",
                                            valuetype=Setting.FILE))
        ProcessingConfig.readSettings()
        self.refreshAlgorithms()
        return True

    def unload(self):
        try:
            from processing.core.ProcessingConfig import ProcessingConfig
        except ImportError:
            return
        ProcessingConfig.removeSetting(SETTING)

    def loadAlgorithms(self):  # noqa: N802 - QGIS's name
        described = registry()
        if described is None:
            return
        from .algorithms import AnalysisAlgorithm, CaseStudyAlgorithm

        for name, spec in described["analyses"].items():
            inputs = [p for p in described.get("input", []) if p["name"] in spec.get("inputs", ())]
            self.addAlgorithm(AnalysisAlgorithm(name, spec, described["kinds"], inputs))
        self.addAlgorithm(CaseStudyAlgorithm())
