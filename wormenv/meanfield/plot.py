"""Figures: the phase diagram T(gamma, R) with the T* = 2 line and the gait points (Fig. 4C, S7).

Draws on a bare ``matplotlib.figure.Figure`` with the Agg canvas: no display, no pyplot state,
and the caller's own backend choice is left alone.
"""
from __future__ import annotations

from matplotlib import patheffects
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from wormenv.meanfield.tangling import CRITICAL_TANGLING_INDEX, GAIT_POINTS, PhaseDiagram

TANGLE_COLOR = "#7b2d8e"    # purple: tangling gaits (Fig. S10A)
UNTANGLE_COLOR = "#2e8b57"  # green: untangling gaits


def plot_phase_diagram(diagram: PhaseDiagram, path=None, *, gait_points=GAIT_POINTS,
                       title: str | None = None):
    """Colour map of T over (gamma, R) on a log gamma axis, the T = T* contour and markers
    for ``gait_points`` ((gamma, R, tangles?) triples: filled purple tangling, green
    untangling). Saves to ``path`` when given.

    The two kinds of gait differ in shape as well as colour (filled circles, white squares)
    and the T* line has a dark outline, so both read on every part of the colour map; the
    legend sits below the axes, where it hides no cell.
    """
    fig = Figure(figsize=(6.0, 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    g, r = diagram.gammas, diagram.loop_numbers
    mesh = ax.pcolormesh(g, r, diagram.mean, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=r"tangling index $\mathcal{T}$")
    t_min, t_max = diagram.mean.min(), diagram.mean.max()
    if g.size > 1 and r.size > 1 and t_min < CRITICAL_TANGLING_INDEX < t_max:
        outline = [patheffects.Stroke(linewidth=3.6, foreground="black"), patheffects.Normal()]
        cs = ax.contour(g, r, diagram.mean, levels=[CRITICAL_TANGLING_INDEX], colors="white",
                        linewidths=2.0)
        cs.set(path_effects=outline)
        labels = ax.clabel(cs, fmt={CRITICAL_TANGLING_INDEX: r"$\mathcal{T}^*=2$"},
                           fontsize=8)
        for text in labels:
            text.set_path_effects([patheffects.Stroke(linewidth=2.0, foreground="black"),
                                   patheffects.Normal()])
    styles = {True: dict(marker="o", color=TANGLE_COLOR, mec="white", mew=1.5,
                         label="tangling gait (sec. 2.5)"),
              False: dict(marker="s", color="white", mec=UNTANGLE_COLOR, mew=2.2,
                          label="untangling gait")}
    for tangles in (True, False):
        points = [(gm, lp) for gm, lp, t in gait_points if bool(t) == tangles]
        if points:
            gm, lp = zip(*points)
            ax.plot(gm, lp, ls="none", ms=8, **styles[tangles])
    if gait_points:
        fig.legend(loc="outside lower center", ncols=2, fontsize=8, frameon=False)
    ax.set_xscale("log")
    ax.set_xlabel(r"chirality number $\gamma = \alpha / 2\pi\lambda$")
    ax.set_ylabel(r"loop number $R = v / \alpha\ell$")
    ax.set_title(title or (f"{diagram.lattice} lattice, $D_R/\\alpha$={diagram.noise:g}, "
                           f"$r/\\ell$={diagram.contact:.3g}, $L/\\ell$={diagram.length:g}, "
                           f"{diagram.n_traj} traj."), fontsize=9)
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig

