"""Builds physics=c's engine, `rcnjax/csrc/cphysics.cc` (XLA FFI targets over MuJoCo's C batch API), at install.

The build is `rcnjax/cbuild.py`'s, against the MuJoCo wheel of the build (a build requirement). Without a C++
compiler the install goes on without the library and says so in one line; physics=c then builds it at first use,
as it does where the installed library was built for another MuJoCo than the one installed beside it.
"""

import importlib.util
import pathlib
import sys

import setuptools
from setuptools.command.build_ext import build_ext

HERE = pathlib.Path(__file__).resolve().parent
spec = importlib.util.spec_from_file_location("cbuild", HERE / "rcnjax" / "cbuild.py")
cbuild = importlib.util.module_from_spec(spec)
spec.loader.exec_module(cbuild)


class BuildCPhysics(build_ext):
    """One C++17 file with its own compile line (`cbuild.compile_library`): no Python headers, no setuptools
    compiler."""

    def build_extension(self, ext):
        try:
            cbuild.compile_library(pathlib.Path(self.get_ext_fullpath(ext.name)))
        except cbuild.BuildError as error:
            print(f"rcnjax: installed without physics=c's engine: {error}", file=sys.stderr)


setuptools.setup(ext_modules=[setuptools.Extension("rcnjax._cphysics", sources=["rcnjax/csrc/cphysics.cc"])],
                 cmdclass={"build_ext": BuildCPhysics})
