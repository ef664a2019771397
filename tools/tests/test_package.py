"""The tools are one installed package: every entry script is a thin caller of its module's main,
and nothing in tools/ edits sys.path or cites documents outside the repository."""

import importlib
import re
from pathlib import Path

TOOLS = Path(__file__).resolve().parents[1]
SCRIPTS = ["bench_torch", "build_bank", "convert_mano", "describe", "export", "make_dataset", "make_fixtures",
           "make_hand", "make_objects", "make_partial_split", "perf_report", "simulate", "train"]


def _sources():
    for p in sorted(TOOLS.rglob("*")):
        if ".venv" in p.parts or "__pycache__" in p.parts or not p.is_file():
            continue
        if p.suffix in (".py", ".sh", ".toml"):
            yield p


def test_entry_scripts_call_the_package():
    assert sorted(p.stem for p in TOOLS.glob("*.py") if p.stem != "conftest") == sorted(SCRIPTS)
    for name in SCRIPTS:
        module = "partdex_tools.train.cli" if name == "train" else f"partdex_tools.{name}"
        assert callable(importlib.import_module(module).main)
        assert f"from {module} import main" in (TOOLS / f"{name}.py").read_text()


def test_no_sys_path_edits_and_no_outside_citations():
    for p in _sources():
        text = p.read_text()
        if p.suffix == ".py" and p.name != "test_package.py":
            assert "sys.path" not in text, p
        if p.name != "test_package.py":
            assert not re.search(r"SPEC\b|§|\.\./shared|WEIGHTS\.md", text), p
