"""Only the host build of the firmware core (cablescaffold._fwcore, cffi API mode): the
project's metadata is in pyproject.toml."""

from setuptools import setup

setup(cffi_modules=["firmware/host/build_fwcore.py:ffibuilder"])
