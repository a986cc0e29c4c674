"""Every ``python -m`` command has the same shape (docs/INTERFACES.md, "Messages and entry points").

``main(argv: list[str] | None = None) -> int``, called by ``sys.exit(main())`` under
``__main__``; ``--help`` prints its usage and exits 0; it logs through ``core.logs`` (a
message of its package reaches stderr once ``main`` has run).
"""

from __future__ import annotations

import ast
import importlib
import inspect
import logging

import pytest

import core.logs

#: ``python -m`` name -> the module that holds its ``main``.
COMMANDS = {
    "render": "render.__main__",
    "validate": "validate.__main__",
    "validate.golden": "validate.golden",
    "validate.sensitivity": "validate.sensitivity",
    "validate.dense_sensitivity": "validate.dense_sensitivity",
    "dataset": "dataset.__main__",
    "stereo": "stereo.__main__",
    "export": "export.__main__",
    "benchmarks": "benchmarks.__main__",
    "benchmarks.bench_dataset": "benchmarks.bench_dataset",
    "scenes.suggest": "scenes.suggest",
}


def _runs_main_under_dunder_main(source: str) -> bool:
    """Whether the module ends in ``if __name__ == "__main__": sys.exit(main())``."""
    for node in ast.parse(source).body:
        if isinstance(node, ast.If) and "__main__" in ast.unparse(node.test):
            return [ast.unparse(statement) for statement in node.body] == ["sys.exit(main())"]
    return False


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_command_has_main_argv_returning_int(command):
    module = importlib.import_module(COMMANDS[command])
    signature = inspect.signature(module.main)
    assert list(signature.parameters) == ["argv"], f"{command}: main{signature}"
    assert signature.parameters["argv"].default is None
    assert signature.return_annotation in (int, "int")
    origin = inspect.getsourcefile(module)
    assert _runs_main_under_dunder_main(inspect.getsource(module)), f"{origin}: no `sys.exit(main())` under __main__"


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help_exits_0_and_sets_up_the_package_logger(command, capsys):
    module = importlib.import_module(COMMANDS[command])
    argv = ["generate", "--help"] if command == "dataset" else ["--help"]
    with pytest.raises(SystemExit) as stop:
        module.main(argv)
    assert stop.value.code == 0
    assert "usage:" in capsys.readouterr().out
    package = command.split(".")[0]
    logging.getLogger(package).info(f"{package}: a message after main ran")
    assert capsys.readouterr().err == f"{package}: a message after main ran\n"
    core.logs.reset()
