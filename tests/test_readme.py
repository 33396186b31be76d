"""The README's examples run, and its quick start is what CI runs."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_python_examples_run() -> None:
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert blocks, "the README has no Python example"
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})


def test_quick_start_is_what_ci_runs() -> None:
    quick = README.split("## Quick start", 1)[1].split("```bash\n", 1)[1].split("```", 1)[0]
    setup, tests = [line for line in quick.splitlines() if line.strip()]
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'pip install -q ".[test]"' in ci and 'pip install ".[test]"' in setup
    assert "railflex analyze" in setup and ".venv/bin/railflex analyze" in ci
    assert tests.endswith("python -m pytest -q") and "python -m pytest -q" in ci


@pytest.mark.parametrize("command", sorted(set(re.findall(r"^\$ railflex ([\w-]+)", README, re.M))))
def test_every_command_shown_exists(command: str) -> None:
    from railflex.cli import build_parser

    parser = build_parser()
    choices = parser._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    assert command in choices
