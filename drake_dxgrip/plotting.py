"""Plots of rolling motions: contact paths on the object (3-D, frame O) and on the plane (2-D,
frame P), optionally with the planning obstacles drawn on the plane (matplotlib figures drawn
without pyplot, so a notebook's backend is left as it is)."""

from __future__ import annotations

import numpy as np


def plot_contact_paths(surface, results, labels, path_png, *, obstacles=None, markers=None,
                       title=None):
    """Write a PNG with the contact paths of rolled ``results`` (each a
    :class:`drake_dxgrip.rolling.RollResult`).

    Parameters
    ----------
    surface : Surface
    results : list of RollResult
    labels : list of str
    path_png : str or Path
    obstacles : planners.obstacles.Obstacles, optional
        Its corridor walls, boxes (their footprints) and workspace disk are drawn on the plane.
    markers : dict of str to (2,) float, optional
        Named points drawn on the plane (e.g. start and goal contacts).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 5.5))  # no pyplot: the caller's backend is left alone
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    mesh = surface.to_trimesh(subdivisions=3)
    v = mesh.vertices
    ax3.plot_trisurf(v[:, 0], v[:, 1], v[:, 2], triangles=mesh.faces, color="0.85",
                     alpha=0.35, linewidth=0)
    ax2 = fig.add_subplot(1, 2, 2)
    for result, label in zip(results, labels):
        c = result.contact_points_O
        ax3.plot(c[:, 0], c[:, 1], c[:, 2], lw=1.2, label=label)
        ax2.plot(result.x[:, 0], result.x[:, 1], lw=1.0, label=label)
    extent = np.ptp(v, axis=0)
    ax3.set_box_aspect(tuple(extent / extent.max()))
    ax3.set_title("contact path on the object (frame O, m)")
    if obstacles is not None:
        _draw_obstacles(ax2, obstacles, np.vstack([r.x for r in results]))
    for name, p in (markers or {}).items():
        ax2.plot(*p, "o", ms=7, label=name)
    ax2.set_title("contact path on the plane (frame P, m)")
    ax2.set_aspect("equal")
    ax2.grid(True, alpha=0.3)
    ax2.legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path_png, dpi=110)


def _draw_obstacles(ax, obstacles, xy):
    from matplotlib.patches import Circle, Rectangle

    lo, hi = xy.min(axis=0) - 0.1, xy.max(axis=0) + 0.1
    if obstacles.corridor is not None and np.isfinite(obstacles.corridor.width):
        half = 0.5 * obstacles.corridor.width
        for y in (-half, half):
            ax.plot([lo[0], hi[0]], [y, y], "k-", lw=2)
        ax.text(lo[0], half, f" corridor, ceiling {obstacles.corridor.height:g} m", va="bottom",
                fontsize=8)
    for i, box in enumerate(obstacles.boxes):
        c, s = np.asarray(box.center, float), np.asarray(box.size, float)
        ax.add_patch(Rectangle(c[:2] - s[:2] / 2, s[0], s[1], color="tab:red", alpha=0.3))
        ax.text(c[0], c[1], f"box {i}", ha="center", fontsize=8)
    if obstacles.workspace is not None and np.isfinite(obstacles.workspace.radius):
        ws = obstacles.workspace
        ax.add_patch(Circle(ws.center, ws.radius, fill=False, ls="--", color="0.4"))


def plot_reconstruction(result, object_spec, path_png):
    """Write a PNG of an exploration: the samples in the object's frame O (3-D), and maps over
    azimuth and elevation of O of the fit's radial error against the true object and of the
    fit's posterior standard deviation (where more exploration is needed).

    Parameters
    ----------
    result : drake_dxgrip.runs.ExplorationResult
        With a fit and ``X_OE``.
    object_spec : str
        The true object (for the error map).
    path_png : str or Path
    """
    from matplotlib.figure import Figure

    from drake_dxgrip.reconstruction.evaluation import ray_exit, true_radius

    X_OE = result.X_OE
    p_O = result.points_E @ X_OE.rotation().matrix().T + X_OE.translation()
    u, v = np.meshgrid(np.linspace(-np.pi, np.pi, 121), np.linspace(-1.5, 1.5, 61))
    d_O = np.stack([np.cos(v) * np.cos(u), np.cos(v) * np.sin(u), np.sin(v)], -1).reshape(-1, 3)
    error = (ray_exit(result.fit, X_OE, d_O) - true_radius(object_spec, d_O)).reshape(u.shape)
    d_E = d_O @ X_OE.rotation().matrix()
    std = result.fit.radius_std(np.arctan2(d_E[:, 1], d_E[:, 0]),
                                np.arcsin(np.clip(d_E[:, 2], -1, 1))).reshape(u.shape)
    fig = Figure(figsize=(15, 4.5))
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    step = max(1, len(p_O) // 3000)
    ax.scatter(*(1e3 * p_O[::step]).T, s=1, c=np.arange(len(p_O))[::step], cmap="viridis")
    ax.set_title(f"{len(p_O)} samples in O (mm), coloured by time")
    ax.set_box_aspect((1, 1, 1))
    for k, (values, title) in enumerate(((1e3 * error, "radial error (mm)"),
                                         (1e3 * std, "posterior std (mm)"))):
        ax = fig.add_subplot(1, 3, 2 + k)
        mesh = ax.pcolormesh(np.degrees(u), np.degrees(v), values, shading="auto",
                             cmap="coolwarm" if k == 0 else "magma")
        fig.colorbar(mesh, ax=ax)
        ax.set_xlabel("azimuth in O (deg)")
        ax.set_ylabel("elevation in O (deg)")
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path_png, dpi=110)
