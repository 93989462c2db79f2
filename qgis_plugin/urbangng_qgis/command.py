"""The urbangng command QGIS runs: where it is, and how to install it when it is not there.

The provider and its algorithms both run it; this module is theirs, so neither imports the other for it.
"""

import os
import shutil

#: The Processing setting (Settings > Options > Processing > Providers > urbangng) and the environment variable
#: that name the urbangng command to run.
SETTING = VARIABLE = "URBANGNG_COMMAND"

#: How to install urbangng in a Python environment of its own, one command per platform; then give its
#: ``urbangng`` command in Settings > Options > Processing > Providers > urbangng (or URBANGNG_COMMAND).
INSTALL = {
    "Windows": "py -m venv %USERPROFILE%\\urbangng && %USERPROFILE%\\urbangng\\Scripts\\pip install urbangng "
               "(command: %USERPROFILE%\\urbangng\\Scripts\\urbangng.exe)",
    "macOS": "python3 -m venv ~/urbangng && ~/urbangng/bin/pip install urbangng (command: ~/urbangng/bin/urbangng)",
    "Linux": "python3 -m venv ~/urbangng && ~/urbangng/bin/pip install urbangng (command: ~/urbangng/bin/urbangng)",
}


def _setting():
    try:
        from processing.core.ProcessingConfig import ProcessingConfig
    except ImportError:  # the Processing plugin is off
        return ""
    return ProcessingConfig.getSetting(SETTING) or ""


def command():
    """The urbangng command: URBANGNG_COMMAND, the provider's setting, or ``urbangng`` on the PATH (None if none)."""
    given = os.environ.get(VARIABLE) or _setting()
    return os.path.expanduser(given) if given else shutil.which("urbangng")


def install_hint():
    """What to do when urbangng cannot be run: one command per platform."""
    return ("urbangng runs in a Python environment of its own. Install it, then give its urbangng command in "
            "Settings > Options > Processing > Providers > urbangng (or the environment variable "
            f"{VARIABLE}): " + "; ".join(f"{k}: {v}" for k, v in INSTALL.items()))
