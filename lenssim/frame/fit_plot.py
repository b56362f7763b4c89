"""``convergence.png`` of ``lenssim fit``: the loss per value of each tried step, on a log scale,
one colour per coarse-to-fine level (its block size), accepted steps as filled markers
(matplotlib, an optional dependency: ``pip install 'lenssim[plot]'``)."""

from __future__ import annotations

from pathlib import Path

from lenssim.base.atomic import atomic_path
from lenssim.base.errors import UserError


def check_plot_available() -> None:
    """One line (exit 2) when matplotlib is missing: it names the package and ``--no-plot``."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise UserError(
            "convergence.png needs matplotlib, which is not installed: pip install matplotlib "
            "(or pip install 'lenssim[plot]'); or pass --no-plot"
        ) from None


def plot_convergence(history: list[tuple[int, float, float]], out_path: Path) -> Path:
    """Plot :attr:`lenssim.frame.fit.FitResult.history` rows (block px, loss per value, λ) into
    ``out_path`` (PNG). A step is accepted when its loss is below the best so far at its level."""
    import math

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=100)
    best: dict[int, float] = {}
    for level, block in enumerate(dict.fromkeys(b for b, _, _ in history)):
        steps = [(i, loss) for i, (b, loss, _) in enumerate(history, 1) if b == block and math.isfinite(loss)]
        accepted = []
        for i, loss in steps:
            if loss < best.get(block, math.inf):
                best[block] = loss
                accepted.append((i, loss))
        colour = f"C{level}"
        ax.semilogy([i for i, _ in steps], [v for _, v in steps], "o", mfc="none", color=colour, ms=4)
        ax.semilogy(
            [i for i, _ in accepted], [v for _, v in accepted], "o-", color=colour, ms=4, label=f"{block}×{block} px"
        )
    ax.set_xlabel("step (tried)")
    ax.set_ylabel("loss per value")
    ax.set_title("lenssim fit: Levenberg–Marquardt, coarse to fine")
    ax.legend(title="level", fontsize=8)
    fig.tight_layout()
    with atomic_path(out_path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return out_path
