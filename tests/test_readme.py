"""The README's shell blocks run as pasted, in order, in one bash session, twice.

Every ```bash, ```sh and ```console block of README.md is run (a console block: its
``$ `` lines) in a ``git clone`` of the checkout (its committed files, with the working
tree's changes to them; untracked files, such as an earlier run's outputs, are not in a
clone), with the checkout's venv and built workspace linked in, not rebuilt. The blocks
run once, then all again in the same clone: a second run must find nothing in its way (a
bag "exists already"), and after each run ``git status`` in the clone must show nothing
(every output git-ignored, under ``out/``). A block that is not meant to be run has
``<!-- not run: REASON -->`` on the line above it. Each block has a time limit; a failing
block is reported with its line in README.md, the run (1 or 2) and the tail of its output.
The session must end with no background job left running: a block that starts nodes also
stops them. The first run's times of the Quickstart and the demo, and the machine's load
while it ran, go to ``out/readme_timings.json`` for ``scripts/readme_numbers.py``.
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import re
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SHELLS = {"bash", "sh", "console"}
#: Seconds one block may take (a loaded 2-core machine; the slowest block, the demo,
#: takes a minute or two there).
BLOCK_TIMEOUT = 420.0
#: How many times the blocks run in a row: a second run finds the first one's outputs.
RUNS = 2
#: Longest the README's user path may grow (reference material belongs in docs/).
MAX_README_LINES = 300
_NOT_RUN = re.compile(r"^<!--\s*not run:(?P<reason>.*?)-->\s*$")
#: Not walked when listing the clone's files: git's data, the linked venv and workspace, caches.
_SKIP = {".git", ".venv", "ros_ws", ".pytest_cache", ".hypothesis", "__pycache__", ".ruff_cache"}
#: Where the first run's timings go (git-ignored), for scripts/readme_numbers.py.
TIMINGS = ROOT / "out" / "readme_timings.json"


@dataclass(frozen=True)
class Block:
    line: int  # line of the opening fence in README.md, 1-based
    lang: str
    text: str
    not_run: str | None  # the reason, when marked not to be run


def shell_blocks(text: str) -> list[Block]:
    """The shell blocks of ``text`` in order, with their not-run marks."""
    lines = text.splitlines()
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        m = re.match(r"^```\s*([A-Za-z0-9_+-]*)\s*$", lines[i])
        if not m:
            i += 1
            continue
        lang, start = m.group(1).lower(), i
        j = i + 1
        while j < len(lines) and not lines[j].startswith("```"):
            j += 1
        if j == len(lines):
            raise AssertionError(f"README.md:{start + 1}: code block never closed")
        if lang in SHELLS:
            body = lines[start + 1 : j]
            if lang == "console":
                body = [ln[2:] for ln in body if ln.startswith("$ ")]
            k = start - 1
            while k >= 0 and not lines[k].strip():
                k -= 1
            mark = _NOT_RUN.match(lines[k].strip()) if k >= 0 else None
            blocks.append(Block(start + 1, lang, "\n".join(body), mark.group("reason").strip() if mark else None))
        i = j + 1
    return blocks


def _not_run_marks(text: str) -> list[int]:
    return [n for n, ln in enumerate(text.splitlines(), 1) if ln.strip().startswith("<!-- not run")]


def test_readme_user_path_is_short():
    n = len(README.read_text().splitlines())
    assert n <= MAX_README_LINES, f"README.md has {n} lines; reference material goes to docs/"


def test_every_skipped_block_says_why_and_marks_a_block():
    text = README.read_text()
    blocks = shell_blocks(text)
    assert [b for b in blocks if b.not_run is None], "README.md: no shell block is run"
    for b in blocks:
        assert b.not_run is None or b.not_run, f"README.md:{b.line}: 'not run' without a reason"
    marked = {b.line for b in blocks if b.not_run is not None}
    for n in _not_run_marks(text):
        # the mark is on the line above a shell block's fence (blank lines between allowed)
        following = [b.line for b in blocks if b.line > n]
        assert following and following[0] in marked, f"README.md:{n}: a 'not run' mark that marks no shell block"


def test_the_parser_sees_marks_console_prompts_and_unclosed_blocks():
    text = "x\n<!-- not run: needs a robot -->\n```bash\necho a\n```\n```console\n$ echo b\nb\n```\n```python\n1\n```\n"
    blocks = shell_blocks(text)
    assert [(b.line, b.lang, b.text, b.not_run) for b in blocks] == [
        (3, "bash", "echo a", "needs a robot"),
        (6, "console", "echo b", None),
    ]
    with pytest.raises(AssertionError, match=re.escape("README.md:1: code block never closed")):
        shell_blocks("```bash\necho\n")


def test_files_the_docs_name_under_examples_are_shipped():
    pages = [README, *sorted((ROOT / "docs").glob("*.md"))]
    missing = []
    for page in pages:
        for n, line in enumerate(page.read_text().splitlines(), 1):
            for m in re.finditer(r"(?<![\w/.])examples/[\w./-]*[\w/]", line):
                if not (ROOT / m.group(0)).exists():
                    missing.append(f"{page.relative_to(ROOT)}:{n}: {m.group(0)}")
    assert not missing, "named but not shipped:\n" + "\n".join(missing)


def _clone_repo(dest: Path) -> None:
    """A ``git clone`` of the checkout at its working tree's state (``git stash create``: the
    tracked files with their uncommitted changes; HEAD when there are none), so that nothing
    untracked, no earlier run's output, comes along. The venv and the built workspace are
    linked, so ``make setup`` in the clone finds everything up to date and the installed
    packages are the checkout's."""

    def git(*args: str, cwd: Path = ROOT) -> str:
        return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True).stdout.strip()

    state = git("stash", "create") or git("rev-parse", "HEAD")
    git("clone", "--quiet", "--shared", "--no-checkout", str(ROOT), str(dest))
    git("checkout", "--quiet", "--detach", state, cwd=dest)
    shutil.rmtree(dest / "ros_ws")
    for linked in (".venv", "ros_ws"):
        (dest / linked).symlink_to(ROOT / linked)


def _untracked(work: Path) -> list[str]:
    """What ``git status`` in the clone shows (the links to the venv and workspace aside)."""
    out = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=all"], cwd=work, check=True, capture_output=True, text=True
    ).stdout.splitlines()
    return [ln for ln in out if ln[3:] not in (".venv", "ros_ws") and not ln[3:].startswith("ros_ws/")]


class _Session:
    """One bash process fed block after block; its output read line by line."""

    def __init__(self, cwd: Path):
        self.proc = subprocess.Popen(
            ["bash", "--noprofile", "--norc"],
            cwd=cwd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=dict(os.environ),
            start_new_session=True,
        )
        self.lines: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()
        self.send("set -e -o pipefail")

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))
        self.lines.put(None)

    def send(self, text: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(text + "\n")
        self.proc.stdin.flush()

    def run(self, script: Path, marker: str, timeout: float) -> tuple[str, list[str]]:
        """Source ``script`` (stdin from /dev/null, so no command reads what comes next);
        ('ok' | 'failed' | 'timeout', its output lines)."""
        self.send(f"source {script} </dev/null\necho {marker}")
        out: list[str] = []
        deadline = time.monotonic() + timeout
        exited_at = None
        while True:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                now = time.monotonic()
                if self.proc.poll() is not None:  # bash exited (set -e); nodes it left may hold the pipe
                    exited_at = exited_at or now
                    if now - exited_at > 2.0:
                        return "failed", out
                if now > deadline:
                    return "timeout", out
                continue
            if line is None:
                return "failed", out
            if line == marker:
                # as an interactive shell does before its next prompt: report finished jobs
                # and drop them from the job table, so the next block's jobs are %1, %2, ...
                self.send("jobs >/dev/null")
                return "ok", out
            out.append(line)

    def close(self) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(timeout=30)


def _tail(lines: list[str], n: int = 40) -> str:
    return "\n".join(lines[-n:]) or "(no output)"


@pytest.mark.system
@pytest.mark.timeout(RUNS * 900)  # a hang guard: one run took 270 s at load average 16-20
def test_readme_shell_blocks_run_as_pasted_twice_in_a_clone():
    blocks = [b for b in shell_blocks(README.read_text()) if b.not_run is None]
    started = time.time()
    # a directory of its own, not pytest's tmp_path: other pytest runs on the machine
    # prune old tmp_path directories, and the blocks run for minutes
    with tempfile.TemporaryDirectory(prefix="tmkit_readme_") as tmp:
        work = Path(tmp) / "repo"
        _clone_repo(work)
        cloned = _files(work)
        took = _run_blocks(blocks, work, Path(tmp) / "blocks", runs=RUNS, after_run=lambda n: _clean(work, n))
        written = _files(work) - cloned
    assert written, "the README's blocks wrote no file (plans, pictures, bags)"
    assert all(f.parts[0] == "out" for f in written), f"written outside out/: {sorted(map(str, written))}"
    # what they wrote stayed in the clone: none of it appeared in the checkout meanwhile
    leaked = sorted(str(f) for f in written if (ROOT / f).exists() and (ROOT / f).stat().st_mtime >= started)
    assert not leaked, f"the README's blocks wrote into the checkout: {leaked}"
    _write_timings(blocks, took)


def _clean(work: Path, run: int) -> None:
    left = _untracked(work)
    assert not left, f"after run {run} of the README's blocks, git status shows: {left}"


def _write_timings(blocks: list[Block], took: list[dict]) -> None:
    """The first run's seconds of the Quickstart (the block that replays into a bag), of the
    demo and of the live system's block, and the load average's range while the blocks ran,
    for scripts/readme_numbers.py."""
    first = took[0]
    quick = [b.line for b in blocks if "tmkit replay" in b.text and "--record" in b.text]
    demo = [b.line for b in blocks if re.search(r"^tmkit demo\b", b.text, re.M)]
    live = [b.line for b in blocks if "tmkit node executor &" in b.text and "--execute" in b.text]
    if not (quick and demo and live):
        return
    TIMINGS.parent.mkdir(exist_ok=True)
    loads = first["loads"]
    TIMINGS.write_text(
        json.dumps(
            {
                "quickstart_s": round(first[quick[0]], 1),
                "demo_s": round(first[demo[0]], 1),
                "live_s": round(first[live[0]], 1),
                "load": [round(min(loads), 1), round(max(loads), 1)],
                "blocks": {str(k): round(v, 1) for k, v in first.items() if isinstance(k, int)},
                "second_run": {str(k): round(v, 1) for k, v in took[-1].items() if isinstance(k, int)},
            },
            indent=1,
        )
        + "\n"
    )


def _files(top: Path) -> set[Path]:
    """Files under ``top`` (relative), not following the linked venv and workspace."""
    out: set[Path] = set()
    for d, dirs, files in os.walk(top):  # links to directories are not followed
        dirs[:] = [x for x in dirs if x not in _SKIP]
        out.update(Path(d, f).relative_to(top) for f in files)
    return out


def _run_blocks(
    blocks: list[Block], work: Path, scripts: Path, runs: int = 1, after_run: Callable[[int], None] | None = None
) -> list[dict]:
    """Run ``blocks`` ``runs`` times in one session; per run ``{line: seconds, "loads": [...]}``."""
    domain = os.environ["ROS_DOMAIN_ID"]  # the test run's own (conftest.py)
    scripts.mkdir()
    session = _Session(work)
    took: list[dict] = []
    try:
        for run in range(1, runs + 1):
            times: dict = {"loads": [os.getloadavg()[0]]}
            for b in blocks:
                script = scripts / f"readme_line_{b.line}.sh"
                script.write_text(b.text + "\n")
                t0 = time.monotonic()
                status, out = session.run(script, f"__readme_block_{b.line}_done__", BLOCK_TIMEOUT)
                times[b.line] = time.monotonic() - t0
                times["loads"].append(os.getloadavg()[0])
                where = f"README.md:{b.line}: the ```{b.lang} block" + (f" (run {run} of {runs})" if runs > 1 else "")
                if status == "timeout":
                    pytest.fail(f"{where} did not finish within {BLOCK_TIMEOUT:g} s; its output's tail:\n{_tail(out)}")
                if status == "failed":
                    code = session.proc.wait(timeout=30)
                    pytest.fail(f"{where} failed (exit {code}); its output's tail:\n{_tail(out)}")
            took.append(times)
            print(f"run {run}: " + ", ".join(f"README.md:{k}: {v:.1f} s" for k, v in times.items() if k != "loads"))
            if after_run is not None:
                after_run(run)
        end = scripts / "end.sh"
        end.write_text('echo "jobs: $(jobs -pr | wc -l) domain: ${ROS_DOMAIN_ID:-unset}"\n')
        status, out = session.run(end, "__end__", 60)
        assert status == "ok", _tail(out)
        assert out[-1] == f"jobs: 0 domain: {domain}", (
            "after the last block: background jobs still running, or env.sh changed ROS_DOMAIN_ID: " + out[-1]
        )
    finally:
        session.close()
    return took


@pytest.mark.system
def test_a_failing_block_is_named_by_its_line_even_while_a_job_holds_the_output(tmp_path):
    text = "# t\n```bash\necho one\n```\n\n```bash\nsleep 60 &\nfalse\n```\n"
    with pytest.raises(pytest.fail.Exception, match=r"README\.md:6: the ```bash block failed \(exit 1\)"):
        _run_blocks(shell_blocks(text), tmp_path, tmp_path / "blocks")


@pytest.mark.system
def test_a_block_that_leaves_a_job_running_fails(tmp_path):
    text = "```bash\nsleep 60 &\n```\n"
    with pytest.raises(AssertionError, match="background jobs still running"):
        _run_blocks(shell_blocks(text), tmp_path, tmp_path / "blocks")


@pytest.mark.system
def test_a_second_run_that_finds_the_first_one_s_output_in_its_way_fails(tmp_path):
    # what the README's bags did before they went to out/ and were removed first
    text = "```bash\nmkdir once\n```\n"
    with pytest.raises(pytest.fail.Exception, match=r"README\.md:1: the ```bash block \(run 2 of 2\) failed"):
        _run_blocks(shell_blocks(text), tmp_path, tmp_path / "blocks", runs=2)


@pytest.mark.system
def test_a_clone_holds_the_working_tree_s_changes_and_no_untracked_file(tmp_path):
    dest = tmp_path / "clone"
    _clone_repo(dest)
    assert (dest / "README.md").read_text() == README.read_text()  # uncommitted edits included
    assert (dest / "ros_ws").resolve() == (ROOT / "ros_ws").resolve()
    assert _untracked(dest) == []
    (dest / "left_over.tmp").write_text("")
    assert _untracked(dest) == ["?? left_over.tmp"]
