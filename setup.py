"""The build's one piece that pyproject.toml cannot say: the wheel carries pitchlab's data.

The repository keeps ``aircraft/``, ``scenarios/`` and ``artefacts/`` at its top level; the build
maps each to the package ``pitchlab._bundled.NAME``, so an installed pitchlab reads them through
``importlib.resources`` (:func:`pitchlab.core.paths.bundled_root`). Each folder holds an
``__init__.py`` only so that an editable install finds it too.
"""

from setuptools import find_packages, setup

DATA = ("aircraft", "scenarios", "artefacts")

setup(
    packages=find_packages(include=["pitchlab", "pitchlab.*"]) + [f"pitchlab._bundled.{d}" for d in DATA],
    package_dir={f"pitchlab._bundled.{d}": d for d in DATA},
    package_data={"pitchlab": ["py.typed"], "pitchlab.outputs": ["init_templates/**/*"], **{f"pitchlab._bundled.{d}": ["**/*"] for d in DATA}},
    exclude_package_data={"": ["__pycache__/*", "*.pyc", "**/__pycache__/*"]},
)
