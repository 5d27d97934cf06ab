"""Side-view rendering of one world: along-track distance vs depth (depth axis down).

Drawn: the sea surface (z = 0), the desired depth z_d (dashed), each vehicle as a
hull glyph rotated by its pitch (nose up on screen for theta > 0, the true angle
whatever the axis scales), the communication edges j -> i between vehicles
(arrows, receiver at the head) and from a marker for the virtual leader v0 to the
vehicles that hear it.

``"rgb_array"`` draws on a private Agg canvas (no pyplot state) and returns an
(H, W, 3) uint8 array.  ``"human"`` draws the same figure in a pyplot window;
with a non-interactive backend (headless machines, CI) the figure is drawn but
not shown.  matplotlib is imported only when a frame is first rendered.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ..dynamics.plant import THETA, X, Z

if TYPE_CHECKING:
    from .core import FleetCore

__all__ = ["FleetRenderer", "RendersWorld0"]

_NON_INTERACTIVE = {"agg", "pdf", "ps", "svg", "pgf", "cairo", "template"}
_SIZE_IN = (6.4, 4.0)
_DPI = 100


class FleetRenderer:
    """Renders world ``world`` of a :class:`~.core.FleetCore`.

    Parameters
    ----------
    mode
        ``"rgb_array"`` or ``"human"``.
    fps
        Frames per second of the human window (pause between frames).
    """

    def __init__(self, mode: str, fps: float = 20.0) -> None:
        if mode not in ("rgb_array", "human"):
            raise ValueError(f"render_mode: must be 'rgb_array' or 'human', got {mode!r}")
        self.mode = mode
        self.fps = float(fps)
        self._fig: Any = None
        self._ax: Any = None
        self._canvas: Any = None

    def _setup(self) -> None:
        if self.mode == "rgb_array":
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self._fig = Figure(figsize=_SIZE_IN, dpi=_DPI)
            self._canvas = FigureCanvasAgg(self._fig)
        else:
            import matplotlib.pyplot as plt

            if plt.get_backend().lower() not in _NON_INTERACTIVE:
                plt.ion()
            self._fig = plt.figure(figsize=_SIZE_IN, dpi=_DPI)
            self._canvas = self._fig.canvas
        self._ax = self._fig.add_subplot(1, 1, 1)

    def render(self, core: FleetCore, world: int = 0) -> np.ndarray | None:
        """Draw world ``world``; an (H, W, 3) uint8 frame for rgb_array, None for human."""
        if self._fig is None:
            self._setup()
        draw_world(self._ax, core, world)
        if self.mode == "rgb_array":
            self._canvas.draw()
            return np.asarray(self._canvas.buffer_rgba())[..., :3].copy()
        import matplotlib.pyplot as plt

        if plt.get_backend().lower() in _NON_INTERACTIVE:
            self._canvas.draw()  # headless: nothing to show
        else:
            self._canvas.draw_idle()
            plt.pause(1.0 / self.fps)
        return None

    def close(self) -> None:
        if self._fig is not None and self.mode == "human":
            import matplotlib.pyplot as plt

            plt.close(self._fig)
        self._fig = self._ax = self._canvas = None


def _hull_marker(theta: float) -> Any:
    """A torpedo-like glyph pointing right, rotated by theta (nose up for theta > 0)."""
    from matplotlib.markers import MarkerStyle
    from matplotlib.path import Path
    from matplotlib.transforms import Affine2D

    verts = [(-1.0, 0.0), (-0.8, 0.22), (0.6, 0.22), (1.0, 0.0), (0.6, -0.22),
             (-0.8, -0.22), (-1.0, 0.0), (-1.0, 0.45), (-0.85, 0.0)]
    codes = [Path.MOVETO] + [Path.LINETO] * 6 + [Path.LINETO, Path.LINETO]
    return MarkerStyle(Path(verts, codes), transform=Affine2D().rotate(float(theta)))


def draw_world(ax: Any, core: FleetCore, world: int = 0) -> None:
    """Draw world ``world`` of ``core`` on the matplotlib axes ``ax`` (cleared first)."""
    ax.clear()
    x = core.x[world]
    along, depth, pitch = x[:, X], x[:, Z], x[:, THETA]
    ok = np.isfinite(along) & np.isfinite(depth) & np.isfinite(pitch)
    zd = float(core.desired()[0][world])
    t = float(core.t[world])
    n = core.n_vehicles
    length = max(v.length for v in core.vehicles)

    a_f, d_f = (along[ok], depth[ok]) if ok.any() else (np.zeros(1), np.array([zd]))
    x_lead = float(a_f.max()) + max(3.0 * length, 0.15 * (np.ptp(a_f) + 10.0 * length))
    x_lo = float(a_f.min()) - 2.0 * length
    x_hi = x_lead + 2.0 * length
    z_lo = min(-2.0, float(d_f.min()) - 5.0, zd - 5.0)
    z_hi = max(float(d_f.max()) + 5.0, zd + 5.0)

    ax.axhspan(z_lo, 0.0, color="#dceefb", zorder=0)  # air above the surface
    ax.axhline(0.0, color="#1f77b4", lw=1.0, zorder=1)
    ax.axhline(zd, color="0.35", ls="--", lw=1.0, zorder=1, label=f"z_d = {zd:.1f} m")
    ax.plot([x_lead], [zd], marker="*", ms=14, color="gold", mec="k", zorder=4, ls="none")
    ax.annotate("v0", (x_lead, zd), xytext=(6, 6), textcoords="offset points", fontsize=8)

    # edges: a*_ij > 0 means i receives from j (j = 0 is the leader)
    adj = core.graph.adjacency
    arrow = {"arrowstyle": "-|>", "lw": 0.8, "shrinkA": 9, "shrinkB": 9}
    for i in range(1, n + 1):
        if not ok[i - 1]:
            continue
        head = (along[i - 1], depth[i - 1])
        for j in np.flatnonzero(adj[i] > 0.0):
            if j == 0:
                tail, style = (x_lead, zd), {"color": "goldenrod", "ls": "--"}
            elif ok[j - 1]:
                tail, style = (along[j - 1], depth[j - 1]), {"color": "0.45"}
            else:
                continue
            ax.annotate("", xy=head, xytext=tail, arrowprops={**arrow, **style}, zorder=2)

    colors = ["C0", "C1", "C2", "C3", "C4", "C5", "C6", "C8", "C9"]
    for i in np.flatnonzero(ok).tolist():
        ax.plot([along[i]], [depth[i]], marker=_hull_marker(pitch[i]), ms=22,
                color=colors[i % len(colors)], mec="k", mew=0.6, ls="none", zorder=3)
        ax.annotate(f"{i + 1}", (along[i], depth[i]), xytext=(0, -13),
                    textcoords="offset points", ha="center", fontsize=8)

    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(z_hi, z_lo)  # depth axis pointing down
    ax.set_xlabel("along-track distance x [m]")
    ax.set_ylabel("depth z [m]")
    ax.set_title(f"t = {t:6.2f} s", fontsize=10)
    ax.legend(loc="lower right", fontsize=8)
    ax.figure.tight_layout()


class RendersWorld0:
    """``render`` / ``close`` / pickling of the single-world shells (PettingZoo, Gymnasium).

    The shell sets ``render_mode``, ``metadata["render_fps"]``, ``core`` and
    ``_renderer = None``; the renderer (a matplotlib figure) is made on the first
    frame and is not pickled.
    """

    render_mode: str | None
    metadata: ClassVar[dict[str, Any]]
    core: FleetCore
    _renderer: FleetRenderer | None

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' or 'human'"
            )
            return None
        if self._renderer is None:
            self._renderer = FleetRenderer(self.render_mode, fps=self.metadata["render_fps"])
        return self._renderer.render(self.core, 0)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # a matplotlib figure does not travel
        return state
