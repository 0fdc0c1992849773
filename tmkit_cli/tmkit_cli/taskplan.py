"""A pure task plan (``tmkit plan --domain D --problem P``, ``tmkit tmsmt`` without a scene),
without click: the command's own path from its start (:func:`plain_plan_args`, run from
``tmkit_cli``'s first lines when the command line is that simple) and the body
:mod:`.plan_cmd` runs for every other spelling of it.

It imports only what task planning needs: the task layer (its domain from tmkit's cache,
the problem read without the ``pddl`` library when it can be), Fast Downward's translator,
not NumPy (the plan file is written by :func:`write_actions`), not the motion layer, not
click, and ``rich`` only when the terminal shows its progress and table
(``tmkit_cli/test/test_plan_imports.py`` checks the set of modules)."""

from __future__ import annotations

import contextlib
import os
import sys
import time


def _echo_err(text: str) -> None:
    """What ``click.echo(text, err=True)`` writes: the text and a line break on stderr, flushed."""
    sys.stderr.write(f"{text}\n")
    sys.stderr.flush()


def write_actions(texts: list[str], stream, header: str | None = None) -> None:
    """An action-only plan file: the text :func:`tmkit_planner.planfile.write` writes for
    ``Plan([Action(t) for t in texts])``, without importing NumPy (the plan file's module
    needs it for motions).  The same checks: ``ValueError`` for an action text or a header
    line a plan file cannot hold."""
    from tmkit_planner.planfile.syntax import BAD_CHAR, BLANKS

    out = []
    if header:
        for hl in header.split("\n"):
            hl = hl[:-1] if hl.endswith("\r") else hl
            if BAD_CHAR.search(hl):
                raise ValueError(f"header line {hl!r} holds a control character; a plan file cannot")
            out.append(f"# {hl}\n" if hl else "#\n")
    for t in texts:
        text = t.strip(BLANKS)
        if not text:
            raise ValueError("action text must not be empty (a plan file cannot hold an empty action)")
        if "#" in text or BAD_CHAR.search(text) is not None:
            raise ValueError(f"action text {text!r} must not contain '#', line breaks or control characters")
        out.append(f"a {text}\n")
    stream.write("".join(out))


def write_actions_file(texts: list[str], path: str, header: str | None = None) -> None:
    """:func:`write_actions` to ``path``, atomically (a temporary file renamed into place; on
    any failure ``path`` is left as it was), as :func:`tmkit_planner.planfile.write_file`."""
    tmp = f"{path}.tmp-{os.getpid()}-actions"
    try:
        with open(tmp, "x", encoding="utf-8", newline="\n") as f:
            write_actions(texts, f, header)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class _Progress:
    """The terminal's progress line and summary table (``rich``, imported only for a terminal);
    elsewhere no progress and the summary as plain ``what: value`` lines on stderr."""

    def __init__(self) -> None:
        self.tty = sys.stderr.isatty()
        self.con = None
        if self.tty:
            from rich.console import Console

            self.con = Console(stderr=True)

    def status(self, text: str):
        if self.con is not None:
            return self.con.status(text)
        return _NoStatus()

    def table(self, title: str, rows: list[tuple[str, str]]) -> None:
        if self.con is None:
            width = max(len(k) for k, _ in rows)
            _echo_err("\n".join([title] + [f"  {k:<{width}}  {v}" for k, v in rows]))
            return
        from rich.table import Table

        t = Table(title=title, show_header=False)
        t.add_column("what")
        t.add_column("value", justify="right")
        for k, v in rows:
            t.add_row(k, v)
        self.con.print(t)


class _NoStatus:
    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None

    def update(self, text: str) -> None:
        return None


def plan_task_only(
    domain_path: str,
    problem_path: str,
    output: str | None,
    timeout: float,
    max_horizon: int,
    optimal: bool | None = None,
) -> int:
    """TMKit without a scene: an action-only plan file."""
    from tmkit_planner import task
    from tmkit_planner.task.fd import make_task_planner

    t0 = time.perf_counter()
    try:
        dom = task.load_task_domain(domain_path)
        prob = task.load_problem_file(dom, problem_path)
    except task.TaskError as e:
        _echo_err(f"error: {e}")
        return 2
    t_ground = time.perf_counter() - t0

    planner = make_task_planner(prob, optimal=optimal, max_horizon=max_horizon)
    deadline = time.monotonic() + timeout if timeout > 0 else None
    ui = _Progress()
    with ui.status("task planning ...") as status:
        try:
            result = planner.next_plan(
                deadline=deadline, on_horizon=lambda h: status.update(f"task planning: horizon {h}")
            )
        except TimeoutError as e:
            _echo_err(f"error: timeout: {e}")
            return 1
    if result is None:
        bound = f" of length {max_horizon} or less" if isinstance(planner, task.SmtPlanner) else ""
        _echo_err(f"error: infeasible: no plan{bound} (proven by the solver)")
        return 1
    texts = [a.text for a in result.actions]
    header = f"task plan for {problem_path} (domain {domain_path})"
    if output and output != "-":
        write_actions_file(texts, output, header=header)
    else:
        write_actions(texts, sys.stdout, header=header)
        sys.stdout.flush()
    rows = [
        ("actions", str(len(result.actions))),
        ("grounded actions", str(len(prob.actions))),
        ("fluents", str(len(prob.fluents))),
        ("horizon", str(result.horizon)),
        ("solver calls", str(planner.stats.solver_calls)),
        ("parse + ground", f"{t_ground:.3f} s"),
        ("encode", f"{planner.stats.encode_time:.3f} s"),
        ("solve", f"{planner.stats.solve_time:.3f} s"),
    ]
    if output and output != "-":
        rows.append(("plan file", output))
    ui.table("tmkit plan", rows)
    return 0


#: ``tmkit plan`` options a plain command line may use: option -> (parameter, default)
_VALUED = {
    "--domain": "domain_path",
    "--problem": "problem_path",
    "-o": "output",
    "--output": "output",
    "--timeout": "timeout",
    "--max-horizon": "max_horizon",
}


def plain_plan_args(args: list[str]) -> dict | None:
    """The parameters of :func:`plan_task_only` for ``plan --domain D --problem P`` with at most
    ``-o/--output``, ``--timeout``, ``--max-horizon`` and ``--optimal``/``--fast``, each once,
    spelled ``--name value`` or ``--name=value`` (click's reading of them); None for any other
    command line, which click parses (with its help, errors and every other option)."""
    if not args or args[0] != "plan":
        return None
    out: dict = {}
    i = 1
    while i < len(args):
        a = args[i]
        if a in ("--optimal", "--fast"):
            if "optimal" in out:
                return None
            out["optimal"] = a == "--optimal"
            i += 1
            continue
        key, eq, val = a.partition("=")
        if key not in _VALUED or (eq and key == "-o"):
            return None
        if not eq:
            if i + 1 >= len(args):
                return None
            val = args[i + 1]
            i += 2
        else:
            i += 1
        name = _VALUED[key]
        if name in out or not val or (val.startswith("-") and val != "-"):
            return None
        out[name] = val
    if "domain_path" not in out or "problem_path" not in out or out["problem_path"] == "-":
        return None
    try:
        out["timeout"] = float(out.get("timeout", 60.0))
        out["max_horizon"] = int(out.get("max_horizon", 40))
    except ValueError:
        return None
    if os.path.isdir(out["problem_path"]) or (out.get("output") not in (None, "-") and os.path.isdir(out["output"])):
        return None  # click's message
    return out


def run_plain(params: dict) -> None:
    """``tmkit plan`` with :func:`plain_plan_args`' parameters, ended as the command ends
    (:func:`tmkit_cli.exit_now`), its unexpected errors reported as the command reports them."""
    from tmkit_cli import DEBUG_ENV, exit_now

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        code = plan_task_only(
            params["domain_path"],
            params["problem_path"],
            params.get("output"),
            params["timeout"],
            params["max_horizon"],
            params.get("optimal"),
        )
    except KeyboardInterrupt:
        _echo_err("tmkit: interrupted")
        code = 130
    except Exception as e:  # as the command group reports it: one line, and how to see more
        if os.environ.get(DEBUG_ENV, "") not in ("", "0"):
            raise
        text = " ".join(str(e).split()) or "(no message)"
        _echo_err(f"tmkit: error: {type(e).__name__}: {text[:2000]}")
        _echo_err(f"tmkit: this is unexpected; rerun with {DEBUG_ENV}=1 for the traceback")
        code = 1
    exit_now(code)
