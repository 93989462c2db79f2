"""Package the QGIS plugin as the zip that QGIS's Plugins > Install from ZIP takes: ``python qgis_plugin/make_zip.py``.

The zip holds one folder, ``urbangng_qgis/``, with ``metadata.txt`` and the provider (no caches). It is written
to ``dist/urbangng_qgis-<version>.zip`` (or the path given), replaced atomically.
"""

from __future__ import annotations

import configparser
import os
import sys
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
PLUGIN = HERE / "urbangng_qgis"


def build(target: Path | None = None) -> Path:
    """Write the plugin's zip and return its path."""
    meta = configparser.ConfigParser()
    meta.read(PLUGIN / "metadata.txt", encoding="utf-8")
    version = meta["general"]["version"]
    target = target or HERE.parent / "dist" / f"urbangng_qgis-{version}.zip"
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_suffix(".zip.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(PLUGIN.rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc":
                zf.write(path, Path("urbangng_qgis") / path.relative_to(PLUGIN))
    os.replace(tmp, target)
    return target


if __name__ == "__main__":
    print(build(Path(sys.argv[1]) if len(sys.argv) > 1 else None))
