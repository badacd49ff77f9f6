"""Package discovery (the rest of the metadata is in pyproject.toml).

``spvmpi/`` and every subpackage under it are found, not listed; the top-level folders
``theory/`` and ``analysis/`` of the source tree (and any subpackage they grow) install inside
the namespace as ``spvmpi.theory`` and ``spvmpi.analysis``: no top-level ``theory`` or
``analysis`` package is installed, so nothing collides with a user's own folders.
"""
from setuptools import find_packages, setup

#: source folder -> the package it installs as
MAPPED = {"theory": "spvmpi.theory", "analysis": "spvmpi.analysis"}

packages = find_packages(include=["spvmpi", "spvmpi.*"])
for folder, name in MAPPED.items():
    packages += [name] + [f"{name}.{sub}" for sub in find_packages(where=folder)]

setup(packages=packages, package_dir={"spvmpi": "spvmpi", **{n: f for f, n in MAPPED.items()}})
