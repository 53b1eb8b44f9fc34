"""``pip install .`` builds the package with its kernels compiled (mubot.cpg.precompile: Numba's, and
the C lane kernel sim/lanes.c with the cc on the machine):
their machine code ships in the wheel beside the sources, so the first command after the install
loads it instead of compiling for ~40 s. The compile runs in the environment being installed
into when it already has Numba (the version that will load the cache), else in the build
environment; if neither works the build goes on and the kernels compile on first use."""

import os
import subprocess
import sys

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildPyWithKernels(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):  # an editable install's kernels cache beside src/ on first use
            return
        lib = os.path.abspath(self.build_lib)
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}  # the in-tree cache, not a user folder
        build_env_path = os.environ.get("PYTHONPATH", "")  # pip's isolated build environment, if any
        errors = []
        for path in (lib, os.pathsep.join(p for p in (lib, build_env_path) if p)):
            cmd = [sys.executable, "-c", "import mubot.cpg.precompile as p; p.compile_kernels()"]
            run = subprocess.run(cmd, env=dict(env, PYTHONPATH=path), cwd=lib, capture_output=True, text=True)
            if run.returncode == 0:
                return
            errors.append(run.stderr.strip().splitlines()[-1:])
        print(f"mubot: the Numba kernels were not compiled at build ({errors}); they compile on first use", file=sys.stderr)


setup(cmdclass={"build_py": BuildPyWithKernels})
