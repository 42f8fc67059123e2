"""``nnac scenarios``: the packaged scenarios, one line each (name and the first line of
its file), and those of the extras with the install that brings them."""
from __future__ import annotations


def cmd_scenarios(args) -> int:
    from nnac_ros.core.scenario import list_extra_scenarios, list_scenarios, resolve_scenario
    names, extras = list_scenarios(), list_extra_scenarios()
    w = max(map(len, [*names, *extras]), default=0)
    for name in names:
        first = resolve_scenario(name).read_text().splitlines()[0].lstrip("# ")
        print(f"{name.ljust(w)}  {first}")
    for name, extra in extras.items():
        first = resolve_scenario(name).read_text().splitlines()[0].lstrip("# ")
        print(f"{name.ljust(w)}  {first} [needs pip install 'nnac-ros[{extra}]']")
    return 0


def register(sub) -> None:
    p = sub.add_parser("scenarios", help="list the packaged scenarios")
    p.set_defaults(func=cmd_scenarios)
