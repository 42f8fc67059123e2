"""The paper's figures for analysed runs, as PNG files (matplotlib, Agg backend).

One run (:func:`plot_run`): ``tracking.png`` (y and yd, Figs. 3/4), ``error.png`` (e),
``control.png`` (u with uL, u_ad, uR, Fig. 6), ``adaptive_vs_delta.png`` (u_ad against
the true Delta, Fig. 5), ``weights.png`` (||w||, ||V||_F, phi, Fig. 7).
Several runs (:func:`plot_compare`): ``compare_tracking.png``, ``compare_error.png`` and
``compare_control.png`` (u of each run stacked, Figs. 4, 9, 10).
A study (:func:`plot_study_lines`, ``nnac sweep --plot``): success rate, median RMS(e)
and median TV(u) against the swept value.

The plant is the paper's academic example, so its signals are dimensionless: their
axes say ``[-]``; time is in seconds.  matplotlib is imported on first use only.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["plot_compare", "plot_run", "plot_study_lines"]

DPI = 120


def _plt():
    import matplotlib
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    return plt


def _mark_divergence(ax, run) -> None:
    if run.diverged_at is not None:
        ax.axvline(run.diverged_at, color="red", ls=":", lw=1,
                   label=f"diverged ({run.diverged_at:.3f} s)")


def _finish(fig, ax_list, path: Path) -> Path:
    for ax in ax_list:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize="small")
    ax_list[-1].set_xlabel("time t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    import matplotlib.pyplot as plt
    plt.close(fig)
    return path


def _subtitle(run) -> str:
    return f"{run.name} ({run.timing}, Td = {run.td * 1e3:g} ms)"


def _title(heading: str, run) -> str:
    """The figure's subject on the first line, the run on the second (wrapped): a long
    bag name never runs off the figure's edge."""
    import textwrap
    return heading + "\n" + "\n".join(textwrap.wrap(_subtitle(run), 80, break_on_hyphens=False))


def _used(a) -> bool:
    """A diagnostic the controller drives: present and not zero throughout (the linear
    and Levant modes publish 0 for the terms they do not have)."""
    return a is not None and bool(np.any(np.nan_to_num(np.asarray(a, float)) != 0.0))


def _mode(run) -> str | None:
    """The controller mode, when the bag records its parameters (simulator bags)."""
    import yaml
    try:
        doc = yaml.safe_load((run.custom_data or {}).get("nnac.params") or "") or {}
        return str(doc["controller_node"]["ros__parameters"]["mode"])
    except (yaml.YAMLError, KeyError, TypeError, AttributeError):
        return None


def _not_used(run) -> str:
    m = _mode(run)
    return "not used in this mode" + (f" ({m})" if m else "")


def plot_run(run, out_dir: str | os.PathLike, prefix: str = "") -> list[Path]:
    """Write the single-run figure set of ``run`` into ``out_dir``.

    Parameters
    ----------
    run : nnac_ros.analysis.runs.Run
    out_dir : str or Path
        Created if missing.
    prefix : str
        Prepended to every file name.

    Returns
    -------
    list of Path
        The PNG files written; figures whose signals the bag lacks are skipped.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = (_tracking_figure, _error_figure, _control_figure, _adaptive_figure, _weights_figure)
    written = (draw(_plt(), run, out, prefix) for draw in figures)
    return [f for f in written if f is not None]


def _series_figure(plt, run, path: Path, height: float, series, heading: str, ylabel: str) -> Path:
    """One panel of signals against time: ``series`` is (values, format, line width, label)
    each, drawn in that order."""
    fig, ax = plt.subplots(figsize=(8, height))
    for values, fmt, lw, label in series:
        ax.plot(run.t, values, fmt, lw=lw, label=label)
    _mark_divergence(ax, run)
    ax.set(title=_title(heading, run), ylabel=ylabel)
    return _finish(fig, [ax], path)


def _tracking_figure(plt, run, out: Path, prefix: str) -> Path:
    return _series_figure(plt, run, out / f"{prefix}tracking.png", 4,
                          [(run.yd, "k--", 1.2, "reference $y_d$"), (run.y, "C0", 1.2, "output $y$")],
                          "Output tracking", "$y$, $y_d$ [-]")


def _error_figure(plt, run, out: Path, prefix: str) -> Path:
    return _series_figure(plt, run, out / f"{prefix}error.png", 3.5, [(run.e, "C3", 1, "$e = y_d - y$")],
                          "Tracking error", "$e$ [-]")


def _control_figure(plt, run, out: Path, prefix: str) -> Path:
    """u and its components uL, u_ad, uR (the ones the law does not use named in the legend)."""
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(run.t, run.u, "k", lw=1.2, label="$u$ (plant input)")
    unused = []
    d = run.diag
    for arr, lab, c in ((d["u_l"], "$u_L$ (linear)", "C0"), (d["u_ad"], "$u_{ad}$ (neural)", "C1"),
                        (d["u_r"], "$u_R$ (robust)", "C2")):
        if _used(arr):
            ax.plot(run.t, arr, c, lw=0.9, label=lab)
        elif arr is not None:
            unused.append(lab.split(" ")[0])
    if unused:
        ax.plot([], [], " ", label=f"{', '.join(unused)}: {_not_used(run)}")
    _mark_divergence(ax, run)
    ax.set(title=_title("Control signal and its components", run), ylabel="control [-]")
    return _finish(fig, [ax], out / f"{prefix}control.png")


def _adaptive_figure(plt, run, out: Path, prefix: str) -> Path | None:
    """u_ad against the true Delta; None (no figure) without both."""
    u_ad = run.diag["u_ad"]
    if u_ad is None or run.delta is None:
        return None
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(run.t, run.delta, "k--", lw=1.2, label=r"true modelling error $\Delta$")
    if _used(u_ad):
        ax.plot(run.t, u_ad, "C1", lw=1, label="NN output $u_{ad}$")
    else:
        ax.plot([], [], " ", label=f"NN output $u_{{ad}}$: {_not_used(run)}")
    _mark_divergence(ax, run)
    ax.set(title=_title("Adaptive term against the modelling error", run),
           ylabel=r"$u_{ad}$, $\Delta$ [-]")
    return _finish(fig, [ax], out / f"{prefix}adaptive_vs_delta.png")


def _weights_figure(plt, run, out: Path, prefix: str) -> Path | None:
    """||w||, ||V||_F and phi, one panel each; one line of text where nothing adapts
    (linear, smc); None without any of them."""
    d, t = run.diag, run.t
    path = out / f"{prefix}weights.png"
    rows = [(a, lab) for a, lab in ((d["w_norm"], r"$\|w\|$"), (d["v_norm"], r"$\|V\|_F$"),
                                    (d["phi"], r"$\phi$")) if a is not None]
    if not rows:
        return None
    if not any(_used(a) for a, _ in rows):
        fig, ax = plt.subplots(figsize=(8, 2.4))
        ax.text(0.5, 0.5, f"{', '.join(lab for _, lab in rows)}: {_not_used(run)}", transform=ax.transAxes,
                ha="center", va="center", fontsize="large", color="0.35")
        ax.set(yticks=[], xlim=(float(t[0]), float(t[-1])) if len(t) > 1 else None,
               title=_title("Adaptive parameters", run))
        return _finish(fig, [ax], path)
    fig, axs = plt.subplots(len(rows), 1, figsize=(8, 2.2 * len(rows) + 0.8), sharex=True, squeeze=False)
    axs = list(axs[:, 0])
    for ax, (a, lab), c in zip(axs, rows, ("C0", "C1", "C2")):
        if _used(a):
            ax.plot(t, a, c, lw=1.2, label=lab)
        else:
            ax.text(0.5, 0.5, f"{lab}: {_not_used(run)}", transform=ax.transAxes, ha="center",
                    va="center", color="0.35")
        ax.set_ylabel(f"{lab} [-]")
    axs[0].set_title(_title("Adaptive parameters", run))
    return _finish(fig, axs, path)


def plot_compare(runs, out_dir: str | os.PathLike, labels=None) -> list[Path]:
    """Overlay figures of several runs in ``out_dir``.

    Parameters
    ----------
    runs : sequence of nnac_ros.analysis.runs.Run
    out_dir : str or Path
        Created if missing.
    labels : sequence of str, optional
        Legend names (default: each run's name).

    Returns
    -------
    list of Path
        ``compare_tracking.png`` (y of each run, yd dashed; one yd when the runs share
        it), ``compare_error.png``, ``compare_control.png`` (u, one panel per run).
    """
    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    labels = list(labels) if labels is not None else [r.name for r in runs]
    if len(labels) != len(runs):
        raise ValueError(f"plot_compare: {len(labels)} labels for {len(runs)} runs")
    files = []
    ref0 = max(runs, key=lambda r: r.steps)
    shared = all(np.allclose(r.yd, ref0.yd[:r.steps], equal_nan=True) for r in runs)

    fig, ax = plt.subplots(figsize=(8, 4.5))
    if shared:
        ax.plot(ref0.t, ref0.yd, "k--", lw=1.2, label="reference $y_d$")
    for i, (r, lab) in enumerate(zip(runs, labels)):
        if not shared:
            ax.plot(r.t, r.yd, f"C{i}", ls="--", lw=0.9, label=f"$y_d$ {lab}")
        ax.plot(r.t, r.y, f"C{i}", lw=1.2,
                label=f"$y$ {lab}" + (f" (diverged {r.diverged_at:.2f} s)" if r.diverged_at is not None else ""))
    ax.set(title="Output tracking", ylabel="$y$, $y_d$ [-]")
    files.append(_finish(fig, [ax], out / "compare_tracking.png"))

    fig, ax = plt.subplots(figsize=(8, 4))
    for i, (r, lab) in enumerate(zip(runs, labels)):
        ax.plot(r.t, r.e, f"C{i}", lw=1, label=lab)
    ax.set(title="Tracking error $e = y_d - y$", ylabel="$e$ [-]")
    files.append(_finish(fig, [ax], out / "compare_error.png"))

    fig, axs = plt.subplots(len(runs), 1, figsize=(8, 1.9 * len(runs) + 0.8), sharex=True,
                            squeeze=False)
    axs = list(axs[:, 0])
    for i, (ax, r, lab) in enumerate(zip(axs, runs, labels)):
        ax.plot(r.t, r.u, f"C{i}", lw=1, label=lab)
        _mark_divergence(ax, r)
        ax.set_ylabel("$u$ [-]")
    axs[0].set_title("Control signal $u$")
    files.append(_finish(fig, axs, out / "compare_control.png"))
    return files


def readable_scale(ax, values, axis: str = "y") -> str:
    """Scale ``ax``'s ``axis`` ("x" or "y") for ``values`` and label it in plain numbers:
    log where the positive finite values span a decade or more (ticks at 1, 2 and 5 per
    decade over at most two decades, else at the powers of ten), else linear with at most
    six ticks and no offset or power of ten beside them (a narrow range on a log axis gives
    crowded labels such as 6.5x10^-2, 6.6x10^-2).  Returns the scale set."""
    from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter, NullLocator
    a = ax.yaxis if axis == "y" else ax.xaxis
    v = np.asarray(values, float)
    v = v[np.isfinite(v) & (v > 0)]
    plain = FuncFormatter(lambda x, _: f"{x:g}")
    if v.size and v.max() >= 10 * v.min():
        (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
        subs = (1.0, 2.0, 5.0) if np.log10(v.max() / v.min()) <= 2.0 else (1.0,)
        a.set_major_locator(LogLocator(base=10, subs=subs))
        a.set_minor_formatter(NullFormatter())
        a.set_major_formatter(plain)
        return "log"
    (ax.set_yscale if axis == "y" else ax.set_xscale)("linear")
    a.set_major_locator(MaxNLocator(nbins=5, steps=[1, 2, 2.5, 5, 10]))
    a.set_minor_locator(NullLocator())
    a.set_major_formatter(plain)
    return "linear"


def plot_study_lines(series, path, xlabel: str, ticks, seeds: int, title: str) -> Path:
    """Success rate, median RMS(e) over the last 5 s and median TV(u) against the swept
    value, one line per series ``(name, x, cells)`` (cells: ``success_rate``,
    ``rms_e_last5_median``, ``tv_u_median``).  A point where every run diverged has no
    median: it is marked with a red x on the bottom edge of those two panels.  One series
    is named in the title, several in a legend."""
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4), sharex=True)
    gone_label = "every run diverged (no median)"
    for name, x, cells in series:
        line, = axes[0].plot(x, [100 * c["success_rate"] for c in cells], marker="o", label=name)
        for ax, key in ((axes[1], "rms_e_last5_median"), (axes[2], "tv_u_median")):
            ax.plot(x, [c[key] if c[key] is not None else float("nan") for c in cells], marker="o",
                    color=line.get_color(), label=name)
            gone = [xi for xi, c in zip(x, cells) if c[key] is None]
            if gone:
                ax.plot(gone, [0.0] * len(gone), ls="none", marker="x", ms=9, mew=2, color="red", clip_on=False,
                        transform=ax.get_xaxis_transform(), label=gone_label, zorder=5)
    axes[0].set_ylabel("success (no divergence) [%]")
    axes[0].set_ylim(-5, 105)
    axes[1].set_ylabel("median RMS(e) over the last 5 s")
    axes[2].set_ylabel("median TV(u)")
    for ax in axes[1:]:         # log only where the medians span a decade or more
        readable_scale(ax, np.concatenate([np.asarray(ln.get_ydata(), float) for ln in ax.get_lines()
                                           if ln.get_label() != gone_label] or [np.zeros(0)]))
    for ax in axes:
        ax.set_xlabel(xlabel)
        ax.grid(True, which="both", alpha=0.3)
        if ticks is not None:
            ax.set_xticks(range(len(ticks)), ticks, rotation=30, fontsize=8)
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    names = [n for n, _, _ in series]
    one = len(names) == 1
    if one:
        handles = [h for h, lab in zip(handles, labels) if lab == gone_label]
        labels = [gone_label] * len(handles)
    if labels:
        fig.legend(handles, labels, loc="lower center", ncol=min(4, len(labels)), fontsize=8)
    fig.suptitle(f"{title}{': ' + names[0] if one else ''} (offline; medians over the runs that did not "
                 f"diverge; up to {seeds} seeds per point)", fontsize=10)
    rows = (len(labels) + 3) // 4
    fig.tight_layout(rect=(0, 0.06 * rows + 0.02, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
