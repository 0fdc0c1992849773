"""The top-level guard of the tmkit command: an unexpected error is one line and a hint, no traceback."""

from __future__ import annotations

import click
import pytest
from click.testing import CliRunner

from tmkit_cli import DEBUG_ENV, _LazyGroup


@click.group(cls=_LazyGroup)
def cli() -> None:
    pass


@cli.command("boom")
def boom() -> None:
    raise RuntimeError("a value\nover two lines")


@cli.command("usage")
def usage() -> None:
    raise click.UsageError("bad option")


@cli.command("exits")
def exits() -> None:
    raise SystemExit(3)


def test_an_unexpected_exception_is_one_line_and_a_hint(monkeypatch):
    monkeypatch.delenv(DEBUG_ENV, raising=False)
    r = CliRunner().invoke(cli, ["boom"])
    assert r.exit_code == 1
    lines = r.output.strip().splitlines()
    assert lines == [
        "tmkit: error: RuntimeError: a value over two lines",
        f"tmkit: this is unexpected; rerun with {DEBUG_ENV}=1 for the traceback",
    ]
    assert "Traceback" not in r.output


def test_the_debug_variable_lets_the_exception_through(monkeypatch):
    monkeypatch.setenv(DEBUG_ENV, "1")
    r = CliRunner().invoke(cli, ["boom"])
    assert isinstance(r.exception, RuntimeError)


@pytest.mark.parametrize("cmd,code", [("usage", 2), ("exits", 3)])
def test_click_errors_and_exit_codes_pass_through(monkeypatch, cmd, code):
    monkeypatch.delenv(DEBUG_ENV, raising=False)
    r = CliRunner().invoke(cli, [cmd])
    assert r.exit_code == code and "unexpected" not in r.output
