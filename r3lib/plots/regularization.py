"""The figure of the regularized minimum time for decreasing epsilon (issue 12, book chapter 5).

:func:`regularized_controls_figure` draws, per joint, the controls of the
regularized collocation solutions over normalized time t/tf, one line per
epsilon (lighter for larger epsilon), over the minimum-time collocation's
control at its grid points.  Lines carry ``gid`` ``"epsilon=<value>"`` and
``"minimum time"``, so that tests can find them.
"""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure


def regularized_controls_figure(solutions: dict, minimum_time, umax: float) -> Figure:
    """``solutions``: epsilon -> regularized collocation solution (t, u, tf); ``minimum_time``:
    the minimum-time collocation on the same maneuver."""
    fig = Figure(figsize=(10, 3.4), layout="constrained")
    axes = fig.subplots(1, 3, sharey=True)
    shades = np.linspace(0.75, 0.0, len(solutions))
    for j, ax in enumerate(axes):
        ax.plot(minimum_time.t / minimum_time.tf, minimum_time.u[:, j], ".", ms=2.5, color="tab:orange",
                label="minimum time (collocation)", gid="minimum time")
        for shade, (eps, sol) in zip(shades, sorted(solutions.items(), reverse=True)):
            ax.plot(sol.t / sol.tf, sol.u[:, j], "-", lw=1.0, color=str(shade), label=f"$\\epsilon$ = {eps:.0e}",
                    gid=f"epsilon={eps:g}")
        ax.set_ylim(-1.1 * umax, 1.1 * umax)
        ax.set_title(f"$u_{j + 1}$ [V]")
        ax.set_xlabel("$t / t_f$")
    axes[-1].legend(fontsize=7, loc="lower right")
    return fig
