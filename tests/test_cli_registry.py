"""The command line's registries name only what exists, and every error the stack defines has the
one root the CLI catches."""

import argparse
import importlib
import inspect
import pkgutil

import pytest

from cursorial.cli import COMMAND_MODULES, build_parser
from cursorial.commands.bench import BENCHES
from robots.errors import CursorialError


@pytest.mark.parametrize("name", COMMAND_MODULES)
def test_every_listed_command_module_exists_and_registers_its_command(name):
    module = importlib.import_module(f"cursorial.commands.{name}")  # a missing module fails here
    sub = argparse.ArgumentParser().add_subparsers()
    module.register(sub)
    assert name in sub.choices


def test_the_parser_has_every_listed_command():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert list(sub.choices) == list(COMMAND_MODULES)


def test_a_listed_module_that_is_missing_fails_loudly(monkeypatch):
    import cursorial.cli

    monkeypatch.setattr(cursorial.cli, "COMMAND_MODULES", (*COMMAND_MODULES, "no_such_command"))
    with pytest.raises(ModuleNotFoundError, match="no_such_command"):
        cursorial.cli.build_parser()


@pytest.mark.parametrize("name", BENCHES)
def test_every_listed_benchmark_exists(name):
    module_name, func = BENCHES[name].split(":")
    assert callable(getattr(importlib.import_module(module_name), func))


def _modules(package: str):
    root = importlib.import_module(package)
    yield root
    for info in pkgutil.walk_packages(root.__path__, f"{package}."):
        yield importlib.import_module(info.name)


def test_every_error_the_stack_defines_derives_from_the_one_root():
    """The CLI turns CursorialError into one line and exit code 2; an error class outside that tree
    would become a traceback. Every module of every layer is imported and searched."""
    found = {}
    for package in ("robots", "ocp", "wbc", "cursorial"):
        for module in _modules(package):
            for _, cls in inspect.getmembers(module, inspect.isclass):
                if cls.__module__ == module.__name__ and issubclass(cls, BaseException):
                    found[f"{cls.__module__}.{cls.__qualname__}"] = cls
    assert "ocp.OcpError" in found and "wbc.WbcError" in found and "robots.errors.RobotError" in found
    strays = sorted(name for name, cls in found.items() if not issubclass(cls, CursorialError))
    assert strays == []
