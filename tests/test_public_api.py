"""The public API: what ``ctma`` and its packages export, and every import the docs and examples show."""

from __future__ import annotations

import importlib
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

import ctma

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(
    name for _, name, is_package in pkgutil.walk_packages(ctma.__path__, "ctma.") if is_package
) + ["ctma"]
IMPORT = re.compile(r"^\s*from\s+(ctma(?:\.\w+)*)\s+import\s+(\([^)]*\)|[^\n]+)", re.M)
INTERNALS = {"LEARNED_BOUNDS", "crafted_payoffs", "tune_malloc", "inverse_cdf_sample", "NAMESPACE"}
"""Helpers that packages once re-exported; they live in their modules."""
TEST_HELPERS = {"crafted_payoffs"}
"""Exported by ctma.testing, the one package for test helpers."""


def test_the_top_level_exports_the_pipeline_lazily() -> None:
    """``import ctma`` loads neither torch nor the pipeline; the first use of a name imports it."""
    code = (
        "import sys, ctma\n"
        "assert 'torch' not in sys.modules and 'ctma.pipeline' not in sys.modules, 'import ctma is not light'\n"
        "from ctma import Pipeline, PipelineConfig, load_config, make\n"
        "import ctma.pipeline, ctma.config\n"
        "assert Pipeline is ctma.pipeline.Pipeline and PipelineConfig is ctma.pipeline.PipelineConfig\n"
        "assert load_config is ctma.config.load_config\n"
        "assert {'Pipeline', 'PipelineConfig', 'load_config', 'make'} <= set(dir(ctma))\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
    with pytest.raises(AttributeError, match="module 'ctma' has no attribute 'Pipline'"):
        ctma.Pipline  # noqa: B018


def test_the_top_level_runs_a_config_file(tmp_path: Path) -> None:
    """The documented two lines: a config from YAML with overrides, handed to the Pipeline."""
    path = tmp_path / "team.yaml"
    path.write_text("name: team\nseed: 1\n")
    config = ctma.load_config(ctma.PipelineConfig, path, ["seed=3"])
    assert isinstance(config, ctma.PipelineConfig) and (config.name, config.seed) == ("team", 3)
    assert ctma.Pipeline(config, tmp_path / "run").config == config


@pytest.mark.parametrize("package", PACKAGES)
def test_every_exported_name_exists_and_no_helper_leaks(package: str) -> None:
    module = importlib.import_module(package)
    exported = getattr(module, "__all__", [])
    assert len(set(exported)) == len(exported), f"{package}.__all__ repeats a name"
    missing = [name for name in exported if not hasattr(module, name)]
    assert not missing, f"{package}.__all__ names what it does not define: {missing}"
    leaked = (INTERNALS - (TEST_HELPERS if package == "ctma.testing" else set())) & {*exported, *vars(module)}
    assert not leaked, f"{package} exports internal helpers: {sorted(leaked)}"


def _shown_imports() -> list[tuple[str, str, str]]:
    """(file, module, name) of every ``from ctma... import name`` in the docs, the README and the examples."""
    files = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")), *sorted((ROOT / "examples").rglob("*.py"))]
    found = []
    for path in files:
        for match in IMPORT.finditer(path.read_text()):
            names = re.sub(r"#[^\n]*", "", match.group(2)).strip("()")
            for item in names.replace("\n", " ").split(","):
                name = item.split(" as ")[0].strip()
                if name.isidentifier():
                    found.append((str(path.relative_to(ROOT)), match.group(1), name))
    return found


def test_every_import_the_docs_and_examples_show_works() -> None:
    shown = _shown_imports()
    assert len(shown) > 50, "the docs and examples show imports"
    broken = []
    for where, module, name in shown:
        try:
            imported = importlib.import_module(module)
        except ImportError as error:
            broken.append(f"{where}: from {module} import {name} ({error})")
            continue
        if not hasattr(imported, name):
            try:
                importlib.import_module(f"{module}.{name}")
            except ImportError:
                broken.append(f"{where}: from {module} import {name}")
    assert not broken, "\n".join(broken)
