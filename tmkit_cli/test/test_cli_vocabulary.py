"""One CLI vocabulary: every option of every ``tmkit`` subcommand, read from click's command objects.

A long option has the same short form wherever it appears; a short form means one long
option everywhere; the renamed options answer with their new names.
"""

from __future__ import annotations

import itertools

import click
from click.testing import CliRunner

from tmkit_cli import main
from tmkit_cli.options import DEFAULT_SCENE


def all_options(group: click.Group = main, path: str = "tmkit") -> list[tuple[str, click.Option]]:
    """``(command path, option)`` for every visible option of every command under ``group``."""
    ctx = click.Context(group)
    out = [(path, p) for p in group.params if isinstance(p, click.Option) and not p.hidden]
    for name in group.list_commands(ctx):
        cmd = group.get_command(ctx, name)
        assert cmd is not None, f"{path} {name} does not load"
        if isinstance(cmd, click.Group):
            out += all_options(cmd, f"{path} {name}")
        else:
            out += [(f"{path} {name}", p) for p in cmd.params if isinstance(p, click.Option) and not p.hidden]
    return out


def _split(opt: click.Option) -> tuple[list[str], list[str]]:
    names = [*opt.opts, *opt.secondary_opts]
    return [n for n in names if n.startswith("--")], [n for n in names if not n.startswith("--")]


def vocabulary_conflicts(options: list[tuple[str, click.Option]]) -> list[str]:
    """Human-readable conflicts: a long option with two short forms (or one only in some
    commands), a short form with two meanings."""
    shorts_of: dict[str, dict[str, list[str]]] = {}  # long -> short ('' for none) -> commands
    meaning_of: dict[str, dict[str, list[str]]] = {}  # short -> long -> commands
    for where, opt in options:
        longs, shorts = _split(opt)
        for long in longs:
            for short in shorts or [""]:
                shorts_of.setdefault(long, {}).setdefault(short, []).append(where)
        for short in shorts:
            meaning_of.setdefault(short, {}).setdefault(longs[0] if longs else opt.name, []).append(where)
    problems = []
    for long, by_short in sorted(shorts_of.items()):
        if len(by_short) > 1:
            shown = "; ".join(f"{s or '(none)'} in {', '.join(w)}" for s, w in sorted(by_short.items()))
            problems.append(f"{long} has different short forms: {shown}")
    for short, by_long in sorted(meaning_of.items()):
        if len(by_long) > 1:
            shown = "; ".join(f"{lo} in {', '.join(w)}" for lo, w in sorted(by_long.items()))
            problems.append(f"{short} means different options: {shown}")
    return problems


def test_every_subcommand_is_listed():
    commands = {w for w, _ in all_options()}
    for name in ("check", "replay", "render", "plot", "record", "demo", "view", "plan", "request", "bench cli"):
        assert f"tmkit {name}" in commands


def test_one_short_form_per_long_option_and_one_meaning_per_short_form():
    assert vocabulary_conflicts(all_options()) == []


def test_the_check_catches_two_meanings_and_two_forms():
    @click.command("a")
    @click.option("-s", "--scene")
    @click.option("-r", "--rate")
    def a(scene, rate):
        pass

    @click.command("b")
    @click.option("-s", "--storage")
    @click.option("--rate")
    def b(storage, rate):
        pass

    problems = vocabulary_conflicts(
        [("a", p) for p in a.params if isinstance(p, click.Option)]
        + [("b", p) for p in b.params if isinstance(p, click.Option)]
    )
    assert problems == [
        "--rate has different short forms: (none) in b; -r in a",
        "-s means different options: --scene in a; --storage in b",
    ]


def test_scene_is_dash_s_and_defaults_alike():
    scene_opts = [(w, o) for w, o in all_options() if "--scene" in o.opts]
    assert {w for w, _ in scene_opts} >= {f"tmkit {c}" for c in ("check", "replay", "render", "plot", "view", "demo")}
    for where, opt in scene_opts:
        assert "-s" in opt.opts, where
        if where in (
            "tmkit plan",
            "tmkit request",
            "tmkit world",
        ):  # task planning only / the planner's own / the world names its scene
            continue
        default = opt.default[0] if opt.multiple else opt.default
        assert default == DEFAULT_SCENE, where
        assert f"default: {DEFAULT_SCENE}" in opt.help, where


def test_speed_scale_everywhere_and_o_is_a_file():
    opts = all_options()
    assert not [w for w, o in opts if "--speed" in o.opts], "--speed is hidden now"
    assert {w for w, o in opts if "--speed-scale" in o.opts} >= {"tmkit replay", "tmkit render", "tmkit plot"}
    for where, opt in opts:
        if "-o" in opt.opts:
            assert "--output" in opt.opts, where
        if "--out-dir" in opt.opts:
            assert not opt.secondary_opts and "-o" not in opt.opts


def test_old_spellings_name_the_new_option(tmp_path):
    runner = CliRunner()
    r = runner.invoke(main, ["demo", "-o", str(tmp_path / "d")])
    assert r.exit_code == 2 and "--out-dir" in r.output
    r = runner.invoke(main, ["demo", "--output-dir", str(tmp_path / "d")])
    assert r.exit_code == 2 and "--out-dir" in r.output
    r = runner.invoke(main, ["record", "-o", str(tmp_path / "bag"), "-s", "sqlite3"])
    assert r.exit_code == 2 and "--storage" in r.output
    r = runner.invoke(main, ["check", "x.tmp", "-r", "0.1"])
    assert r.exit_code == 2 and "--resolution" in r.output
    r = runner.invoke(main, ["replay", "x.tmp", "--speed", "0.5", "--speed-scale", "0.5"])
    assert r.exit_code == 2 and "--speed-scale" in r.output
    r = runner.invoke(main, ["replay", "x.tmp", "--speed", "1.5"])
    assert r.exit_code == 2 and "(0, 1]" in r.output


def test_a_retired_spelling_does_not_fire_when_the_new_option_is_given():
    from tmkit_cli.options import retired_option

    @click.command()
    @click.option("--out-dir", "output_dir", default="d")
    @retired_option("-o", use="--out-dir DIR")
    @retired_option("--output-dir", use="--out-dir DIR")
    def cmd(output_dir):
        click.echo(f"dir={output_dir}")

    r = CliRunner().invoke(cmd, ["--out-dir", "x"])
    assert r.exit_code == 0 and r.output == "dir=x\n", r.output
    r = CliRunner().invoke(cmd, [])
    assert r.exit_code == 0 and r.output == "dir=d\n", r.output
    r = CliRunner().invoke(cmd, ["--output-dir", "x"])
    assert r.exit_code == 2 and "--out-dir" in r.output


def test_old_speed_still_works_with_a_warning(tmp_path):
    plan = tmp_path / "p.tmp"
    plan.write_text("m a\np 0\n")
    out = tmp_path / "p.png"
    r = CliRunner().invoke(main, ["plot", str(plan), "-o", str(out), "--speed", "0.5", "--scene", "/nonexistent.yaml"])
    assert "--speed is now --speed-scale" in r.output
    assert r.exit_code == 2  # got as far as loading the scene


def test_help_names_every_node():
    from tmkit_cli.node_cmd import NODES

    top = CliRunner().invoke(main, ["--help"])
    assert top.exit_code == 0, top.output
    lines = top.output.splitlines()
    (at,) = [i for i, ln in enumerate(lines) if ln.strip().startswith("node ")]
    # the entry and its wrapped continuation lines (indented deeper than a command name)
    entry = [lines[at], *itertools.takewhile(lambda ln: ln.startswith(" " * 6), lines[at + 1 :])]
    line = " ".join(ln.strip() for ln in entry)
    sub = CliRunner().invoke(main, ["node", "--help"])
    for name in NODES:
        assert name in line, f"tmkit --help does not name the node {name}: {line.strip()}"
        assert name in sub.output.split("ROS_ARGS passed")[0], f"tmkit node --help does not name {name}"
