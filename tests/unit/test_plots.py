"""The single-run figures: every title fits in its figure with a default (long) bag name,
and the terms a mode does not have are said to be unused instead of drawn as zeros."""
from pathlib import Path

import numpy as np
import pytest

from nnac_ros.analysis import plots
from nnac_ros.analysis.runs import load_run
from nnac_ros.bag.sim_bag import write_sim_bag
from nnac_ros.core import Scenario, simulate

LONG_NAME = "robust-unmodelled-lockstep-20250101-120000"


@pytest.fixture(scope="module", params=["robust", "linear", "smc"])
def run(request, tmp_path_factory):
    bag = tmp_path_factory.mktemp("bags") / request.param
    sc = Scenario.load(request.param)
    write_sim_bag(bag, simulate(sc, 0.3), params_yaml=sc.to_yaml())    # the mode is then known
    r = load_run(bag)
    r.name = LONG_NAME            # the name nnac launch gives its bags: <scenario>-<mode>-<time>
    return request.param, r


def _figures(monkeypatch):
    """Every figure as it is saved (matplotlib's public Figure.savefig, spied on): its
    texts beyond the figure's edge, its lines and its words."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    seen = {}
    savefig = Figure.savefig

    def spy(fig, path, *args, **kwargs):
        out = savefig(fig, path, *args, **kwargs)      # laid out, legends made: as in the file
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        r = canvas.get_renderer()
        fb = fig.bbox
        axs = fig.axes
        texts = [ax.title for ax in axs] + [t for ax in axs for t in ax.texts]
        seen[Path(path).name] = {
            "outside": [t.get_text() for t in texts if t.get_text() and not (
                t.get_window_extent(r).x0 >= fb.x0 - 1 and t.get_window_extent(r).x1 <= fb.x1 + 1)],
            "lines": {ln.get_label(): np.asarray(ln.get_ydata(), float) for ax in axs for ln in ax.get_lines()},
            "text": " ".join([t.get_text() for t in texts] + [t.get_text() for ax in axs if ax.get_legend()
                                                               for t in ax.get_legend().get_texts()]),
        }
        return out
    monkeypatch.setattr(Figure, "savefig", spy)
    return seen


def test_titles_fit_and_unused_terms_are_named(run, monkeypatch, tmp_path):
    mode, r = run
    seen = _figures(monkeypatch)
    files = plots.plot_run(r, tmp_path)
    assert {f.name for f in files} >= {"tracking.png", "control.png", "adaptive_vs_delta.png", "weights.png"}
    for name, fig in seen.items():
        assert not fig["outside"], f"{name}: text beyond the figure's edge: {fig['outside']}"
        assert LONG_NAME in fig["text"].replace("\n", "")
    for name in ("control.png", "adaptive_vs_delta.png", "weights.png"):
        zero = [lab for lab, y in seen[name]["lines"].items() if y.size and not np.any(np.nan_to_num(y))]
        assert not zero, f"{name}: all-zero lines drawn: {zero}"
    if mode in ("linear", "smc"):
        for name in ("adaptive_vs_delta.png", "weights.png", "control.png"):
            assert f"not used in this mode ({mode})" in seen[name]["text"], name
    else:
        assert "not used" not in seen["weights.png"]["text"]
