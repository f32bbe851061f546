"""Build hook: compile the simulation kernel ahead of time into the package (see formflight.sim.loader).

All metadata is in pyproject.toml. The kernel module is an extension built by numba's
ahead-of-time compiler; where that fails (no C compiler, say), the package is built without
it and runs numba's just-in-time kernel instead. FORMFLIGHT_REQUIRE_AOT=1 makes the failure an error.
"""

import os
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent
META = "_kernel_aot.json"  # the module's description, beside it (formflight.sim.loader.meta_file)


class BuildKernel(build_ext):
    def run(self):
        # (build_ext.run clears inplace while it builds: an editable install sets editable_mode)
        self.runs_in_place = bool(self.inplace or self.editable_mode)
        super().run()

    def build_extension(self, ext):
        if ext.name != "formflight._kernel_aot":
            return super().build_extension(ext)
        dest = Path(self.get_ext_fullpath(ext.name)).parent
        sys.path.insert(0, str(ROOT / "src"))
        try:
            from formflight import build

            # in place (an editable install): the package runs from here, so numba's cache is filled too
            path = build.build(dest, fill_jit_cache=getattr(self, "runs_in_place", False))
            print(f"formflight: ahead-of-time kernel built: {path}")
        except Exception as err:  # the package works without it (build.Unavailable: numba cannot build it here)
            for stale in dest.glob("_kernel_aot*"):  # an earlier build's, left in build/: not shipped
                stale.unlink()
            if os.environ.get("FORMFLIGHT_REQUIRE_AOT"):
                raise
            print(f"formflight: WARNING: the ahead-of-time kernel was not built; runs will compile numba's "
                  f"just-in-time kernel on first use (formflight warmup retries the build): {err}", file=sys.stderr)


    def copy_extensions_to_source(self):
        """In place (an editable install): the module's description (META) goes with it."""
        super().copy_extensions_to_source()
        build_py = self.get_finalized_command("build_py")
        for ext in self.extensions:
            inplace_file, regular_file = self._get_inplace_equivalent(build_py, ext)
            meta = Path(regular_file).with_name(META)
            if meta.exists():
                self.copy_file(str(meta), str(Path(inplace_file).with_name(meta.name)), level=self.verbose)

    def get_outputs(self):
        out = super().get_outputs()
        return out + [str(Path(f).with_name(META)) for f in out if "_kernel_aot" in Path(f).name]


setup(ext_modules=[Extension("formflight._kernel_aot", sources=[])], cmdclass={"build_ext": BuildKernel})
