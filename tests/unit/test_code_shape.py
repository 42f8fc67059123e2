"""The shape of the code: no function or method in the package and the node programs
longer than MAX_LINES unless its docstring says why (a line starting "Long because").

A long function is allowed, but it has to be a choice that is written down: a reader
meeting 120 lines should learn from the docstring whether they are one state machine that
reads best in one piece, or a function that grew."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("nnac_ros", "plant_node", "controller_node", "reference_node")
MAX_LINES = 80
REASON = "Long because"

#: (file, qualified name) of long functions tolerated without a stated reason (none now);
#: an entry must go once its function is split or states its reason (the test says so)
LONG_FUNCTIONS_ALLOWED: set[tuple[str, str]] = set()


def _functions(tree):
    """(qualified name, node) of every function and method, nested ones included."""
    def walk(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield prefix + child.name, child
                yield from walk(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                yield from walk(child, f"{prefix}{child.name}.")
            else:
                yield from walk(child, prefix)
    return walk(tree, "")


def _states_reason(fn) -> bool:
    doc = ast.get_docstring(fn) or ""
    return any(line.strip().startswith(REASON) for line in doc.splitlines())


def long_functions() -> dict:
    """(file, qualified name) -> lines, for every function over MAX_LINES without a reason."""
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            for name, fn in _functions(ast.parse(path.read_text(), rel)):
                lines = fn.end_lineno - fn.lineno + 1
                if lines > MAX_LINES and not _states_reason(fn):
                    out[(rel, name)] = lines
    return out


def test_no_function_is_long_without_a_stated_reason():
    found = long_functions()
    new = {k: v for k, v in found.items() if k not in LONG_FUNCTIONS_ALLOWED}
    assert not new, (f"functions over {MAX_LINES} lines whose docstring does not say why (a line starting "
                     f"{REASON!r}); split them or say why: {new}")


def test_the_allowlist_names_only_functions_still_long():
    stale = LONG_FUNCTIONS_ALLOWED - set(long_functions())
    assert not stale, f"no longer long (or stating why): remove from LONG_FUNCTIONS_ALLOWED: {sorted(stale)}"


def test_the_checker_sees_long_functions_and_reasons():
    src = ("def f():\n" + "    x = 1\n" * MAX_LINES
           + "\nclass C:\n    def g(self):\n        '''Long because: a test.'''\n" + "        y = 2\n" * MAX_LINES)
    found = dict(_functions(ast.parse(src)))
    assert set(found) == {"f", "C.g"}
    assert found["f"].end_lineno - found["f"].lineno + 1 > MAX_LINES and not _states_reason(found["f"])
    assert _states_reason(found["C.g"])


#: rclpy names that are not public API: allowed in nnac_ros/ros/rclpy_private.py alone
PRIVATE_RCLPY = ("_rclpy", "take_message", "_parameter_overrides", "service_take_request")
PRIVATE_DOOR = "nnac_ros/ros/rclpy_private.py"


def private_rclpy_uses() -> dict:
    """file -> the private rclpy names its code (not its comments or docstrings) uses."""
    import io
    import tokenize
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            names = {tok.string for tok in tokenize.generate_tokens(io.StringIO(path.read_text()).readline)
                     if tok.type == tokenize.NAME and tok.string in PRIVATE_RCLPY}
            if names:
                out[rel] = sorted(names)
    return out


def test_private_rclpy_is_used_behind_one_door():
    uses = private_rclpy_uses()
    assert set(uses) == {PRIVATE_DOOR}, uses
    assert uses[PRIVATE_DOOR] == sorted(PRIVATE_RCLPY)


def test_the_rclpy_door_refuses_another_rclpy_in_one_line():
    import pytest

    from nnac_ros.ros import rclpy_private
    rclpy_private.check_version("7.1.6")
    for other in ("7.2.0", "8.0.1", None):
        with pytest.raises(ImportError, match=r"needs rclpy 7\.1\.x") as err:
            rclpy_private.check_version(other)
        assert "\n" not in str(err.value)
