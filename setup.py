"""Build hook: every build of the package (``pip install .``, ``pip wheel .``, the editable install that ``make``
runs) compiles the numba kernels ahead of time into it (:func:`uav_secrecy.aot.build`).

The metadata is in ``pyproject.toml``; this file only adds the step to ``build_py``. The kernels are compiled in
a child process, ``python -m uav_secrecy.aot --output-dir <package in the build directory>``, from the sources
being built, with numba's cache in the build's temporary directory (not the user's). Without a C compiler the
step prints why and the package is built without the module: its kernels then run on numba's JIT.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.dist import Distribution

SRC = Path(__file__).resolve().parent / "src"


class BuildPyWithKernels(build_py):
    """``build_py``, then the compiled kernels next to the package's modules: in the build directory, or in
    ``src/uav_secrecy`` for an editable install (where the package is imported from)."""

    def run(self) -> None:
        super().run()
        editable = getattr(self, "editable_mode", False)
        root = SRC if editable else Path(self.build_lib)
        build_temp = Path(self.get_finalized_command("build").build_temp).resolve()
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")])),
                   NUMBA_CACHE_DIR=str(build_temp / "numba-cache"))
        self.announce("compiling the numba kernels ahead of time (uav_secrecy.aot)", level=2)
        subprocess.run([sys.executable, "-m", "uav_secrecy.aot", "--output-dir", str(root / "uav_secrecy")],
                       env=env, check=False)


class PlatformDistribution(Distribution):
    """The wheel holds a compiled extension: tag it for this Python and platform, not ``py3-none-any``."""

    def has_ext_modules(self) -> bool:
        return True


setup(cmdclass={"build_py": BuildPyWithKernels}, distclass=PlatformDistribution)
