"""The shape of the command line: ``nnac_ros/cli/main.py`` builds the parser from the
command modules of ``nnac_ros/cli/`` (each with its ``register(sub)``), and no package
below registers an ``nnac`` subcommand of its own."""
import ast
from pathlib import Path

import nnac_ros
from nnac_ros.cli import main as cli

PACKAGE = Path(nnac_ros.__file__).parent
ENTRY = {"__init__", "__main__", "main"}


def test_every_command_module_is_registered_by_the_entry_point():
    modules = {p.stem for p in (PACKAGE / "cli").glob("*.py")} - ENTRY
    registered = {m.__name__.rsplit(".", 1)[-1] for m in cli.COMMANDS}
    assert registered == modules, f"not in main.COMMANDS: {modules - registered}; gone: {registered - modules}"
    assert all(callable(getattr(m, "register", None)) for m in cli.COMMANDS)


def test_each_command_runs_a_function_of_its_cli_module():
    subs = cli.build_parser().subcommands()
    assert set(subs) == {"scenarios", "sim", "bench", "record", "launch", "montecarlo", "sweep", "design",
                         "reproduce", "soak", "analyze", "compare", "bag", "bag verify", "bag recover", "bag info",
                         "play"}
    owner = {name: p.get_default("func").__module__ for name, p in subs.items() if name != "bag"}
    assert all(mod.startswith("nnac_ros.cli.") for mod in owner.values()), owner
    for name in ("scenarios", "sim", "record", "launch", "montecarlo", "sweep", "design", "reproduce", "soak"):
        assert owner[name] == f"nnac_ros.cli.{name}", (name, owner[name])


def test_no_package_below_the_cli_registers_a_subcommand():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if (PACKAGE / "cli") in path.parents:
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.FunctionDef) and (node.name == "register" or node.name.startswith("cmd_")):
                found.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {node.name}")
    assert found == [], f"the command line belongs in nnac_ros/cli/: {found}"
