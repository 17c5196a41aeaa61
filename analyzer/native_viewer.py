"""Starting the native rerun viewer for ``--rerun``, with its usage analytics turned off.

The rerun viewer and CLI collect usage analytics by default and the environment variable does
not stop that, so the viewer runs with a private temporary ``HOME`` in which
``rerun analytics disable`` has been run first. The SDK alone (logging, saving) sends nothing.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from shoal.errors import ShoalError


def rerun_executable() -> str:
    """The ``rerun`` CLI beside this Python (the venv's), else the one on PATH."""
    local = Path(sys.executable).with_name("rerun")
    if local.exists():
        return str(local)
    found = shutil.which("rerun")
    if found is None:
        raise ShoalError("--rerun: the rerun executable is not installed (pip install "
                         "rerun-sdk); use --save FILE.rrd or --web instead")
    return found


def spawn_viewer(port: int) -> subprocess.Popen[bytes]:
    """Start ``rerun --port PORT`` detached, analytics disabled; returns the process."""
    exe = rerun_executable()
    home = tempfile.mkdtemp(prefix="shoal-rerun-home-")
    env = {**os.environ, "HOME": home, "XDG_CONFIG_HOME": os.path.join(home, ".config"),
           "XDG_DATA_HOME": os.path.join(home, ".local", "share")}
    subprocess.run([exe, "analytics", "disable"], env=env, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, check=False, timeout=30)
    proc = subprocess.Popen([exe, "--port", str(port)], env=env, stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    time.sleep(0.5)  # let it bind its port before the SDK connects (the SDK retries anyway)
    return proc
