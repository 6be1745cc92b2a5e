"""Every fenced ```python block of README.md runs as written.

Each block runs alone in a fresh interpreter (``sys.executable``) at the repository root,
with ``MUJOCO_GL`` removed from the environment (as a new user's shell would have it), and
must exit 0; a failure shows the block and its stderr.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
BLOCK_TIMEOUT_S = 600
_OPEN = re.compile(r"^(?P<indent> {0,3})(?P<fence>`{3,}|~{3,})\s*(?P<info>[^\s`]*)")


@dataclass(frozen=True, slots=True)
class CodeBlock:
    line: int  # 1-based line of the opening fence
    code: str


def python_blocks(markdown: str) -> list[CodeBlock]:
    """The fenced code blocks whose info string is ``python``, in order (CommonMark fences:
    up to 3 spaces of indent, which the block's lines lose; closed by a fence of the same
    character at least as long, or by the end of the text)."""
    blocks: list[CodeBlock] = []
    lines = markdown.splitlines()
    i = 0
    while i < len(lines):
        m = _OPEN.match(lines[i])
        if not m:
            i += 1
            continue
        fence, indent = m["fence"], len(m["indent"])
        close = re.compile(rf"^ {{0,3}}{re.escape(fence[0])}{{{len(fence)},}}\s*$")
        body: list[str] = []
        j = i + 1
        while j < len(lines) and not close.match(lines[j]):
            line = lines[j]
            body.append(line[min(indent, len(line) - len(line.lstrip(" "))) :])
            j += 1
        if m["info"].lower() == "python":
            blocks.append(CodeBlock(line=i + 1, code="\n".join(body) + "\n"))
        i = j + 1
    return blocks


def run_block(code: str) -> subprocess.CompletedProcess[str]:
    """Run ``code`` as README's reader would: a fresh interpreter at the repository root,
    ``MUJOCO_GL`` unset."""
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    return subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=BLOCK_TIMEOUT_S,
    )


def _readme_blocks() -> list[CodeBlock]:
    return python_blocks(README.read_text(encoding="utf-8"))


@pytest.mark.slow
@pytest.mark.parametrize("block", _readme_blocks(), ids=lambda b: f"README.md:{b.line}")
def test_readme_python_block_runs(block: CodeBlock) -> None:
    proc = run_block(block.code)
    assert proc.returncode == 0, (
        f"README.md line {block.line}: block exited {proc.returncode}\n"
        f"--- block ---\n{block.code}--- stderr ---\n{proc.stderr}"
    )


def test_only_python_fences_are_taken_with_their_indent_removed() -> None:
    markdown = textwrap.dedent("""\
        Text.

        ```bash
        minesim build x
        ```

        ```python
        import math
        print(math.pi)
        ```

          ~~~~ Python
          if True:
              x = 1
          ~~~~

        ```python
        unclosed = True
    """)
    blocks = python_blocks(markdown)
    assert [b.line for b in blocks] == [7, 12, 17]
    assert blocks[0].code == "import math\nprint(math.pi)\n"
    assert blocks[1].code == "if True:\n    x = 1\n"
    assert blocks[2].code == "unclosed = True\n"


def test_a_broken_block_is_reported_with_its_error() -> None:
    proc = run_block("import minesim\nraise SystemExit('this snippet is broken')\n")
    assert proc.returncode != 0
    assert "this snippet is broken" in proc.stderr
