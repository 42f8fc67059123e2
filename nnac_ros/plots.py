"""The paper's figures for analysed runs, as PNG files (matplotlib, Agg backend).

One run (:func:`plot_run`): ``tracking.png`` (y and yd, Figs. 3/4), ``error.png`` (e),
``control.png`` (u with uL, u_ad, uR, Fig. 6), ``adaptive_vs_delta.png`` (u_ad against
the true Delta, Fig. 5), ``weights.png`` (||w||, ||V||_F, phi, Fig. 7).
Several runs (:func:`plot_compare`): ``compare_tracking.png``, ``compare_error.png`` and
``compare_control.png`` (u of each run stacked, Figs. 4, 9, 10).

The plant is the paper's academic example, so its signals are dimensionless: their
axes say ``[-]``; time is in seconds.  matplotlib is imported on first use only.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["plot_run", "plot_compare"]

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
    run : nnac_ros.analysis.Run
    out_dir : str or Path
        Created if missing.
    prefix : str
        Prepended to every file name.

    Returns
    -------
    list of Path
        The PNG files written; figures whose signals the bag lacks are skipped.
    """
    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t, files = run.t, []

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, run.yd, "k--", lw=1.2, label="reference $y_d$")
    ax.plot(t, run.y, "C0", lw=1.2, label="output $y$")
    _mark_divergence(ax, run)
    ax.set(title=_title("Output tracking", run), ylabel="$y$, $y_d$ [-]")
    files.append(_finish(fig, [ax], out / f"{prefix}tracking.png"))

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(t, run.e, "C3", lw=1, label="$e = y_d - y$")
    _mark_divergence(ax, run)
    ax.set(title=_title("Tracking error", run), ylabel="$e$ [-]")
    files.append(_finish(fig, [ax], out / f"{prefix}error.png"))

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, run.u, "k", lw=1.2, label="$u$ (plant input)")
    unused = []
    for arr, lab, c in ((run.u_l, "$u_L$ (linear)", "C0"), (run.u_ad, "$u_{ad}$ (neural)", "C1"),
                        (run.u_r, "$u_R$ (robust)", "C2")):
        if _used(arr):
            ax.plot(t, arr, c, lw=0.9, label=lab)
        elif arr is not None:
            unused.append(lab.split(" ")[0])
    if unused:
        ax.plot([], [], " ", label=f"{', '.join(unused)}: {_not_used(run)}")
    _mark_divergence(ax, run)
    ax.set(title=_title("Control signal and its components", run), ylabel="control [-]")
    files.append(_finish(fig, [ax], out / f"{prefix}control.png"))

    if run.u_ad is not None and run.delta is not None:
        fig, ax = plt.subplots(figsize=(8, 4))
        ax.plot(t, run.delta, "k--", lw=1.2, label=r"true modelling error $\Delta$")
        if _used(run.u_ad):
            ax.plot(t, run.u_ad, "C1", lw=1, label="NN output $u_{ad}$")
        else:
            ax.plot([], [], " ", label=f"NN output $u_{{ad}}$: {_not_used(run)}")
        _mark_divergence(ax, run)
        ax.set(title=_title("Adaptive term against the modelling error", run),
               ylabel=r"$u_{ad}$, $\Delta$ [-]")
        files.append(_finish(fig, [ax], out / f"{prefix}adaptive_vs_delta.png"))

    rows = [(a, lab) for a, lab in ((run.w_norm, r"$\|w\|$"), (run.v_norm, r"$\|V\|_F$"),
                                    (run.phi, r"$\phi$")) if a is not None]
    if rows and not any(_used(a) for a, _ in rows):      # linear, smc: nothing adapts
        fig, ax = plt.subplots(figsize=(8, 2.4))
        ax.text(0.5, 0.5, f"{', '.join(lab for _, lab in rows)}: {_not_used(run)}", transform=ax.transAxes,
                ha="center", va="center", fontsize="large", color="0.35")
        ax.set(yticks=[], xlim=(float(t[0]), float(t[-1])) if len(t) > 1 else None,
               title=_title("Adaptive parameters", run))
        files.append(_finish(fig, [ax], out / f"{prefix}weights.png"))
    elif rows:
        fig, axs = plt.subplots(len(rows), 1, figsize=(8, 2.2 * len(rows) + 0.8), sharex=True,
                                squeeze=False)
        axs = list(axs[:, 0])
        for ax, (a, lab), c in zip(axs, rows, ("C0", "C1", "C2")):
            if _used(a):
                ax.plot(t, a, c, lw=1.2, label=lab)
            else:
                ax.text(0.5, 0.5, f"{lab}: {_not_used(run)}", transform=ax.transAxes, ha="center",
                        va="center", color="0.35")
            ax.set_ylabel(f"{lab} [-]")
        axs[0].set_title(_title("Adaptive parameters", run))
        files.append(_finish(fig, axs, out / f"{prefix}weights.png"))
    return files


def plot_compare(runs, out_dir: str | os.PathLike, labels=None) -> list[Path]:
    """Overlay figures of several runs in ``out_dir``.

    Parameters
    ----------
    runs : sequence of nnac_ros.analysis.Run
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
