"""The report's Markdown, rendered from data: the Jinja2 templates of
``nnac_ros/report/templates`` (one per document or section, a shared table macro in
``macros.md.j2``), the number formats they use as filters, and the splice of a section
between its BEGIN/END markers into a report already written.

The data come from :func:`nnac_ros.report.reproduce.report_data`,
:func:`nnac_ros.report.sensitivity.context` and :func:`nnac_ros.report.design.context`;
the verdicts from :mod:`nnac_ros.report.verdicts`.
"""
from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

TEMPLATES = Path(__file__).with_name("templates")


def fmt(v, nd: int = 4) -> str:
    """The report's number: ``-`` for None, yes/no, ``nd`` significant digits."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{nd}g}" if math.isfinite(v) else str(v)
    return str(v)


def g(v, nd: int = 3) -> str:
    """``nd`` significant digits, ``-`` for None."""
    return "-" if v is None else f"{v:.{nd}g}"


def pct(x) -> str:
    """A rate as a whole per cent."""
    return f"{100 * x:.0f} %"


def verdict(ok) -> str:
    """The word of a verdict: True holds, False does not, None partly."""
    return "Holds" if ok is True else "Does not hold" if ok is False else "Partly"


@lru_cache(maxsize=1)
def environment():
    import jinja2
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True, autoescape=False)
    env.filters.update(fmt=fmt, g=g, pct=pct, verdict=verdict, f=format, stem=lambda p: Path(p).stem,
                       nums=lambda xs, spec="g": ", ".join(format(x, spec) for x in xs))
    return env


def render(template: str, **context) -> str:
    """The text of ``templates/<template>`` filled with ``context``."""
    return environment().get_template(template).render(**context)


def insert_section(report: Path, text: str, begin: str, end: str,
                   before: str = "## Observations beyond the paper") -> None:
    """Put ``text`` into ``report``: in place of an earlier version (between ``begin``
    and ``end``), else before the heading ``before`` (else at the end)."""
    doc = report.read_text()
    if begin in doc and end in doc:
        a, b = doc.index(begin), doc.index(end) + len(end)
        doc = doc[:a] + text.rstrip("\n") + doc[b:]
    elif before in doc:
        i = doc.index(before)
        doc = doc[:i] + text + "\n" + doc[i:]
    else:
        doc = doc.rstrip("\n") + "\n\n" + text
    report.write_text(doc)
