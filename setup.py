"""Package layout that pyproject.toml cannot state alone: the top-level templates/ folder is
installed as the package ``nhcodegen.templates`` (so a non-editable install finds its templates),
beside ``nhcodegen`` and the committed ``generated`` robots."""

from setuptools import find_packages, setup

setup(
    packages=[*find_packages(include=["nhcodegen", "nhcodegen.*", "generated", "generated.*"]), "nhcodegen.templates"],
    package_dir={"nhcodegen.templates": "templates"},
)
