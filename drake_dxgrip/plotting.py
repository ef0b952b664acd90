"""Plots of rolling motions, plans and explorations, as matplotlib figures drawn without pyplot
(a notebook's backend is left as it is).

- :func:`plot_contact_paths`: a few rolled paths, each its own colour, on the object (3-D, frame
  O) and on the plane (frame P): the demo's figure.
- :func:`plot_plan`: a rolling plan, its contact trace coloured by progress along the plan, the
  object's outline at a few poses seen from above and from the side, the obstacles, start and
  goal: ``dxgrip plan --plot``.
- :func:`plot_reconstruction`: an exploration's samples coloured by time, and maps of the fit's
  radial error and posterior standard deviation: ``dxgrip explore --plot``.
- :func:`plot_execution`: a plan executed by the gripper, planned against achieved: the lower
  contact's path on the lower pad, the joints, and the pose's distance from the plan:
  ``dxgrip execute --plot``.
- :func:`plot_sweep`: a sweep's final errors against its reconstruction errors, and open
  against closed loop: ``dxgrip sweep --plot``.

Every function returns the :class:`matplotlib.figure.Figure` and writes it to ``path_png``
unless that is None.  Lengths are in metres unless an axis label says otherwise.
"""

from __future__ import annotations

import numpy as np

#: The colour map of progress along a plan and of time.
PROGRESS_CMAP = "viridis"


def _save(fig, path_png):
    if path_png is not None:
        fig.savefig(path_png, dpi=110)
    return fig


def _label_axes_3d(ax, frame: str, unit: str = "m") -> None:
    ax.set_xlabel(f"x_{frame} ({unit})")
    ax.set_ylabel(f"y_{frame} ({unit})")
    ax.set_zlabel(f"z_{frame} ({unit})", labelpad=6)


def _draw_surface(ax, surface, subdivisions: int = 3):
    """The object's surface, translucent grey, in a 3-D axes with equal scales; its mesh."""
    mesh = surface.to_trimesh(subdivisions=subdivisions)
    v = mesh.vertices
    ax.plot_trisurf(v[:, 0], v[:, 1], v[:, 2], triangles=mesh.faces, color="0.85",
                    alpha=0.35, linewidth=0)
    extent = np.ptp(v, axis=0)
    ax.set_box_aspect(tuple(extent / extent.max()), zoom=0.9)  # room for the labels
    _label_axes_3d(ax, "O")
    return mesh


def plot_contact_paths(surface, results, labels, path_png=None, *, obstacles=None,
                       markers=None, title=None):
    """The contact paths of rolled ``results`` (each a
    :class:`drake_dxgrip.rolling.RollResult`), each its own colour, on the object and on the
    plane.

    Parameters
    ----------
    surface : Surface
    results : list of RollResult
    labels : list of str
    path_png : str or Path, optional
        Where to write the PNG (not written if None).
    obstacles : planners.obstacles.Obstacles, optional
        Its corridor walls, boxes (their footprints) and workspace disk are drawn on the plane.
    markers : dict of str to (2,) float, optional
        Named points drawn on the plane (e.g. start and goal contacts), metres in P.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 5.8), layout="constrained")  # no pyplot: the backend is left alone
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    _draw_surface(ax3, surface)
    ax2 = fig.add_subplot(1, 2, 2)
    for result, label in zip(results, labels):
        c = result.contact_points_O
        ax3.plot(c[:, 0], c[:, 1], c[:, 2], lw=1.2, label=label)
        ax2.plot(result.x[:, 0], result.x[:, 1], lw=1.0, label=label)
    ax3.set_title("contact path on the object (frame O)")
    if obstacles is not None:
        _draw_obstacles(ax2, obstacles, np.vstack([r.x for r in results]))
    starts = np.unique(np.round([r.x[0] for r in results], 9), axis=0)
    ax2.plot(starts[:, 0], starts[:, 1], "ko", ms=5, label="start")
    for name, p in (markers or {}).items():
        ax2.plot(*p, "o", ms=7, label=name)
    ax2.set_title("contact path on the plane (frame P)")
    ax2.set_xlabel("x_P (m)")
    ax2.set_ylabel("y_P (m)")
    ax2.set_aspect("equal")
    ax2.grid(True, alpha=0.3)
    ax2.legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    return _save(fig, path_png)


def _draw_obstacles(ax, obstacles, xy, *, view: str = "top", label: bool = True):
    """Draw ``obstacles`` on the plane (``view="top"``: x-y of P) or in the vertical x-z plane
    of P (``view="side"``: the corridor's ceiling, the boxes' side faces), over the x range of
    the points ``xy`` (n, 2) plus 10 cm."""
    from matplotlib.patches import Circle, Rectangle

    lo, hi = xy.min(axis=0) - 0.1, xy.max(axis=0) + 0.1
    corridor = obstacles.corridor
    if view == "top":
        if corridor is not None and np.isfinite(corridor.width):
            half = 0.5 * corridor.width
            for y in (-half, half):
                ax.plot([lo[0], hi[0]], [y, y], "k-", lw=2)
            if label:
                ax.text(lo[0], half, f" corridor wall (width {corridor.width:g} m)",
                        va="bottom", fontsize=8)
        for i, box in enumerate(obstacles.boxes):
            c, s = np.asarray(box.center, float), np.asarray(box.size, float)
            ax.add_patch(Rectangle(c[:2] - s[:2] / 2, s[0], s[1], color="tab:red", alpha=0.3))
            ax.text(c[0], c[1], f"box {i}", ha="center", fontsize=8)
        if obstacles.workspace is not None and np.isfinite(obstacles.workspace.radius):
            ws = obstacles.workspace
            ax.add_patch(Circle(ws.center, ws.radius, fill=False, ls="--", color="0.4"))
        return
    ax.axhline(0.0, color="k", lw=1)
    if corridor is not None and np.isfinite(corridor.height):
        ax.plot([lo[0], hi[0]], [corridor.height, corridor.height], "k-", lw=2)
        if label:
            ax.text(lo[0], corridor.height, f" ceiling ({corridor.height:g} m)", va="bottom",
                    fontsize=8)
    for i, box in enumerate(obstacles.boxes):
        c, s = np.asarray(box.center, float), np.asarray(box.size, float)
        ax.add_patch(Rectangle((c[0] - s[0] / 2, c[2] - s[2] / 2), s[0], s[2],
                               color="tab:red", alpha=0.3))
        ax.text(c[0], c[2], f"box {i}", ha="center", fontsize=8)


def _outline(points):
    """The closed outline (k + 1, 2) of 2-D ``points`` (their convex hull)."""
    from scipy.spatial import ConvexHull

    hull = points[ConvexHull(points).vertices]
    return np.vstack([hull, hull[:1]])


def plot_plan(surface, plan, rolled, path_png=None, *, obstacles=None, goal_contact=None,
              title=None, poses: int = 6):
    """A rolling plan as a user reads it.

    Left, the contact's trace on the object (frame O); right, seen from above (the plane,
    x-y of P) and from the side (x-z of P): the contact's trace on the plane, thin and
    coloured by progress along the plan (metres of rolling, the colour bar), the configuration
    path the plan follows (its waypoints, dashed), the object's outline at ``poses`` poses
    evenly spaced along the plan (coloured by the same progress, with a line from the object's
    origin to the tip of its x_O axis, so that turning and tilting show), the goal pose's
    outline (dashed grey), start and goal contacts, and the obstacles (corridor walls and
    ceiling, boxes, workspace).

    Parameters
    ----------
    surface : Surface
    plan : drake_dxgrip.planners.rolling_planner.RollingPlan
    rolled : RollResult
        ``plan.plane_path`` rolled from ``plan.start_pose`` (:func:`~drake_dxgrip.rolling.
        roll_on_plane`): the trace and the poses.
    path_png : str or Path, optional
        Where to write the PNG (not written if None).
    obstacles : planners.obstacles.Obstacles, optional
    goal_contact : (2,) float, optional
        The goal's contact point, metres in P (default: the goal pose's).
    title : str, optional
    poses : int
        Number of outlines drawn along the plan (start and end included).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import LineCollection
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    from drake_dxgrip.rolling import pose_from_state

    cmap = colormaps[PROGRESS_CMAP]
    path = np.asarray(plan.plane_path, float)
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    total = float(along[-1]) if along[-1] > 0 else 1.0
    norm = Normalize(0.0, total)
    s_mid = 0.5 * (rolled.s[1:] + rolled.s[:-1])

    # Where the outlines go: vertices of the plan evenly spaced in progress.
    picks = np.unique(np.searchsorted(along, np.linspace(0.0, along[-1], max(2, poses))))
    picks = np.minimum(picks, len(rolled.states) - 1)
    mesh = surface.to_trimesh(subdivisions=2)
    v_O = np.asarray(mesh.vertices)
    tip = int(np.argmax(v_O[:, 0]))  # the surface point on O's +x axis (or nearest it)

    def placed(X_PO):
        return v_O @ X_PO.rotation().matrix().T + X_PO.translation()

    placements = [(along[k], placed(pose_from_state(surface, rolled.states[k]))) for k in picks]
    goal = placed(plan.goal_pose)
    goal_xy = (np.asarray(goal_contact, float) if goal_contact is not None
               else np.asarray(plan.goal_pose.translation()[:2]))
    everything = np.vstack([rolled.x] + [p[:, :2] for _, p in placements] + [goal[:, :2]])

    y_lo, y_hi = everything[:, 1].min() - 0.05, everything[:, 1].max() + 0.05
    z_top = max(float(max(p[:, 2].max() for _, p in placements)), float(goal[:, 2].max()))
    corridor = obstacles.corridor if obstacles is not None else None
    if corridor is not None and np.isfinite(corridor.height):
        z_top = max(z_top, corridor.height)
    if corridor is not None and np.isfinite(corridor.width):
        y_lo, y_hi = min(y_lo, -0.5 * corridor.width - 0.04), max(y_hi, 0.5 * corridor.width + 0.04)
    z_lo, z_hi = -0.02, z_top + 0.05
    x_lo, x_hi = everything[:, 0].min() - 0.1, everything[:, 0].max() + 0.1
    # The views from above and from the side at one scale, 6 inches tall together: as wide
    # as that makes them, next to a 3-D view 5.5 inches wide.
    views = float(np.clip(6.0 * (x_hi - x_lo) / (y_hi - y_lo + z_hi - z_lo), 4.0, 12.0))
    fig = Figure(figsize=(5.5 + views + 1.0, 7.5), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=(5.5, views),
                            height_ratios=(y_hi - y_lo, z_hi - z_lo))
    ax3 = fig.add_subplot(grid[:, 0], projection="3d")
    top = fig.add_subplot(grid[0, 1])
    side = fig.add_subplot(grid[1, 1], sharex=top)

    # On the object.
    _draw_surface(ax3, surface)
    c_O = rolled.contact_points_O
    ax3.add_collection3d(Line3DCollection(np.stack([c_O[:-1], c_O[1:]], axis=1),
                                          colors=cmap(norm(s_mid)), linewidths=0.8))
    ax3.set_title("contact's trace on the object (frame O)")

    # From above.
    top.add_collection(LineCollection(np.stack([rolled.x[:-1], rolled.x[1:]], axis=1),
                                      colors=cmap(norm(s_mid)), linewidths=0.35, alpha=0.8))
    top.plot([], [], color=cmap(0.5), lw=1.0, label="contact's trace (colour: progress)")
    if obstacles is not None:
        _draw_obstacles(top, obstacles, everything, view="top")
        _draw_obstacles(side, obstacles, everything, view="side")
    else:
        side.axhline(0.0, color="k", lw=1)
    route = np.array([np.asarray(w[0], float) for w in plan.waypoints])
    top.plot(route[:, 0], route[:, 1], "k--", lw=1.0, marker=".", ms=6,
             label="configuration path (waypoints)")
    for i, (progress, p_P) in enumerate(placements):
        colour = cmap(norm(progress))
        centre = p_P.mean(axis=0)
        for ax, (a, b) in ((top, (0, 1)), (side, (0, 2))):
            ring = _outline(p_P[:, [a, b]])
            ax.plot(ring[:, 0], ring[:, 1], color=colour, lw=1.6,
                    label="object at a few poses (line: its x_O axis)"
                    if (i == 0 and ax is top) else None)
            ax.plot([centre[a], p_P[tip, a]], [centre[b], p_P[tip, b]], color=colour, lw=1.6)
    for ax, (a, b) in ((top, (0, 1)), (side, (0, 2))):
        ring = _outline(goal[:, [a, b]])
        ax.plot(ring[:, 0], ring[:, 1], ls="--", color="0.45", lw=1.2,
                label="goal pose" if ax is top else None)
        centre = goal.mean(axis=0)
        ax.plot([centre[a], goal[tip, a]], [centre[b], goal[tip, b]], ls="--", color="0.45",
                lw=1.2)
    top.plot(*path[0], "^", color="tab:green", ms=10, mec="k", label="start contact", zorder=5)
    top.plot(*goal_xy, "*", color="tab:red", ms=14, mec="k", label="goal contact", zorder=5)
    top.set_title("seen from above: the plane (frame P)")
    top.set_xlabel("x_P (m)")
    top.set_ylabel("y_P (m)")
    top.set_aspect("equal", adjustable="box")
    top.grid(True, alpha=0.3)
    ax3.legend(*top.get_legend_handles_labels(), loc="upper center", fontsize=9,
               bbox_to_anchor=(0.5, 0.02), ncols=2)
    side.set_title("seen from the side (frame P)")
    side.set_xlabel("x_P (m)")
    side.set_ylabel("z_P (m)")
    side.set_aspect("equal", adjustable="box")
    side.grid(True, alpha=0.3)
    top.set_xlim(x_lo, x_hi)
    top.set_ylim(y_lo, y_hi)
    side.set_ylim(z_lo, z_hi)
    colourbar = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=[top, side],
                             shrink=0.9, pad=0.01)
    colourbar.set_label("progress along the plan (m of rolling)")
    if title:
        fig.suptitle(title)
    return _save(fig, path_png)


def plot_reconstruction(result, object_spec, path_png=None):
    """An exploration: the samples in the object's frame O (3-D, coloured by the simulated
    time they were taken at), and maps over azimuth and elevation of O of the fit's radial
    error against the true object and of the fit's posterior standard deviation (where more
    exploration is needed).

    Parameters
    ----------
    result : drake_dxgrip.runs.ExplorationResult
        With a fit and ``X_OE``.
    object_spec : str
        The true object (for the error map).
    path_png : str or Path, optional
        Where to write the PNG (not written if None).

    Returns
    -------
    matplotlib.figure.Figure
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
    fig = Figure(figsize=(16, 4.8))
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    step = max(1, len(p_O) // 3000)
    index = np.arange(len(p_O))
    history = np.asarray(result.sample_history, float).reshape(-1, 2)
    if len(history):  # (time s, samples so far): when each sample was first counted
        k = np.minimum(np.searchsorted(history[:, 1], index, side="right"), len(history) - 1)
        colour, what = history[k, 0], "taken by simulated time (s)"
    else:
        colour, what = index.astype(float), "sample number"
    points = ax.scatter(*(1e3 * p_O[::step]).T, s=1, c=colour[::step], cmap=PROGRESS_CMAP)
    fig.colorbar(points, ax=ax, shrink=0.7, pad=0.12, label=what)
    ax.set_title(f"{len(p_O)} samples in O, coloured by time")
    _label_axes_3d(ax, "O", "mm")
    ax.set_box_aspect((1, 1, 1))
    for k, (values, title, label) in enumerate((
            (1e3 * error, "fit's radial error against the object", "radial error (mm)"),
            (1e3 * std, "fit's posterior standard deviation", "posterior std (mm)"))):
        ax = fig.add_subplot(1, 3, 2 + k)
        limit = float(np.nanmax(np.abs(values))) if k == 0 else None  # error: 0 in white
        mesh = ax.pcolormesh(np.degrees(u), np.degrees(v), values, shading="auto",
                             cmap="coolwarm" if k == 0 else "magma",
                             vmin=-limit if limit else None, vmax=limit)
        fig.colorbar(mesh, ax=ax, label=label)
        ax.set_xlabel("azimuth in O (deg)")
        ax.set_ylabel("elevation in O (deg)")
        ax.set_title(title)
    fig.tight_layout()
    return _save(fig, path_png)


def plot_execution(result, path_png=None, *, goal_contact=None, pad_radius: float = 0.022,
                   contact_radius: float | None = None):
    """A plan executed by the gripper, planned (dashed) against achieved (solid), over the
    motion: the lower contact's path on the lower pad in the grasp frame G (the pad's cover and
    the contact's allowed disk drawn, the start, the goal and the end marked), the jaw offset
    and the two pad angles, and the object's distance from the plan's ``X_LO(t)`` (angle and
    contact).

    Parameters
    ----------
    result : drake_dxgrip.execution.ExecutionResult
        With its ``trace`` (every 0.1 s of the motion).
    path_png : str or Path, optional
        Where to write the PNG (not written if None).
    goal_contact : (2,) float, optional
        The goal contact point in G (m), marked.
    pad_radius : float
        The lower pad's radius (m).
    contact_radius : float, optional
        The radius the contact was planned within (m), drawn dashed.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    from drake_dxgrip.execution import TRACE_COLUMNS

    trace = {name: np.asarray(result.trace, float).reshape(-1, len(TRACE_COLUMNS))[:, k]
             for k, name in enumerate(TRACE_COLUMNS)}
    t = trace["t"]
    fig = Figure(figsize=(16, 4.8))
    ax = fig.add_subplot(1, 3, 1)
    circle = np.linspace(0.0, 2.0 * np.pi, 181)
    ax.plot(1e3 * pad_radius * np.cos(circle), 1e3 * pad_radius * np.sin(circle), "k-", lw=1,
            label="lower pad")
    if contact_radius is not None:
        ax.plot(1e3 * contact_radius * np.cos(circle), 1e3 * contact_radius * np.sin(circle),
                "k:", lw=1, label="planned within")
    ax.plot(1e3 * trace["planned_contact_x"], 1e3 * trace["planned_contact_y"], "--",
            color="tab:blue", label="planned")
    ax.plot(1e3 * trace["contact_x"], 1e3 * trace["contact_y"], "-", color="tab:orange",
            label="achieved")
    if len(t):
        ax.plot(1e3 * trace["contact_x"][0], 1e3 * trace["contact_y"][0], "o", color="tab:green",
                label="start")
        ax.plot(1e3 * trace["contact_x"][-1], 1e3 * trace["contact_y"][-1], "s",
                color="tab:orange", label="end")
    if goal_contact is not None:
        ax.plot(*(1e3 * np.asarray(goal_contact, float)), "*", color="k", ms=10, label="goal")
    ax.set_aspect("equal")
    ax.set_xlabel("x_G (mm)")
    ax.set_ylabel("y_G (mm)")
    ax.set_title("the lower contact on the lower pad (G)")
    ax.legend(fontsize="small", loc="upper right")
    ax = fig.add_subplot(1, 3, 2)
    ax.plot(t, 1e3 * trace["commanded_offset"], "--", color="tab:blue")
    ax.plot(t, 1e3 * trace["offset"], "-", color="tab:blue", label="offset (mm)")
    for name, colour in (("lower_pad", "tab:green"), ("upper_pad", "tab:red")):
        ax.plot(t, trace[f"commanded_{name}"], "--", color=colour)
        ax.plot(t, trace[name], "-", color=colour, label=f"{name.replace('_', ' ')} (rad)")
    ax.set_xlabel("t from the motion's start (s)")
    ax.set_title("the joints: commanded (dashed), achieved")
    ax.legend(fontsize="small")
    ax = fig.add_subplot(1, 3, 3)
    history = np.asarray(result.history, float).reshape(-1, 3)
    ax.plot(history[:, 0], np.degrees(history[:, 1]), label="angle (deg)")
    ax.plot(history[:, 0], 1e3 * history[:, 2], label="contact (mm)")
    ax.set_xlabel("t from the motion's start (s)")
    ax.set_title(f"off the plan; at the end {np.degrees(result.error_angle):.2f} deg, "
                 f"{1e3 * result.error_contact:.2f} mm from the goal")
    ax.legend(fontsize="small")
    fig.tight_layout()
    return _save(fig, path_png)


#: A sweep's loops, each its colour and marker.
_LOOP_STYLE = {"off": ("tab:red", "o", "open loop"), "mocap": ("tab:blue", "s", "closed: mocap"),
               "estimate": ("tab:green", "^", "closed: estimate")}


def plot_sweep(rows, path_png=None):
    """A sweep's table (:func:`drake_dxgrip.sweep.run_sweep`): the final angle error against
    the reconstruction's rms radial error (relative to the object's mean radius), each loop its
    colour, a closed-loop cell's error after its first plan (what open loop would have left)
    hollow and joined to its final error; and the final angle and contact errors of each loop,
    cell by cell.  Failed cells are not drawn; they are counted in the titles.

    Parameters
    ----------
    rows : list of dict
        The table's rows (drake_dxgrip.sweep.COLUMNS).
    path_png : str or Path, optional
        Where to write the PNG (not written if None).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    from drake_dxgrip.execution import goal_targets

    done = [r for r in rows if r["angle_error_deg"] is not None]
    failed = len(rows) - len(done)
    fig = Figure(figsize=(17, 4.8))
    ax = fig.add_subplot(1, 3, 1)
    for loop, (colour, marker, label) in _LOOP_STYLE.items():
        mine = [r for r in done if r["closed_loop"] == loop and r["recon_rms_rel"] is not None]
        if not mine:
            continue
        x = np.array([100.0 * r["recon_rms_rel"] for r in mine])
        final = np.array([r["angle_error_deg"] for r in mine])
        ax.scatter(x, final, color=colour, marker=marker, label=label, zorder=3)
        if loop != "off":
            first = np.array([r["first_angle_error_deg"] for r in mine], float)
            ax.scatter(x, first, facecolors="none", edgecolors=colour, marker=marker,
                       label=f"{label}: after the first plan", zorder=3)
            for xi, a, b in zip(x, first, final):
                ax.plot([xi, xi], [a, b], ":", color=colour, lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("reconstruction rms radial error (% of the mean radius)")
    ax.set_ylabel("final angle error (deg)")
    ax.set_title(f"final error against reconstruction error ({len(done)} cells"
                 + (f", {failed} failed" if failed else "") + ")")
    ax.legend(fontsize="small")
    loops = [loop for loop in _LOOP_STYLE if any(r["closed_loop"] == loop for r in done)]
    for panel, (key, scale, label) in enumerate((("angle_error_deg", 1.0, "angle (deg)"),
                                                 ("contact_error_m", 1e3, "contact (mm)"))):
        ax = fig.add_subplot(1, 3, 2 + panel)
        for k, loop in enumerate(loops):
            colour, marker, _ = _LOOP_STYLE[loop]
            values = [scale * r[key] for r in done if r["closed_loop"] == loop]
            jitter = np.linspace(-0.2, 0.2, len(values)) if len(values) > 1 else np.zeros(1)
            ax.scatter(k + jitter, values, color=colour, marker=marker, zorder=3)
            ax.plot([k - 0.3, k + 0.3], [np.median(values)] * 2, "-", color=colour, lw=2)
            target = scale * goal_targets(loop)[panel]
            ax.plot([k - 0.4, k + 0.4], [target, target], "k--", lw=1)
        ax.set_xticks(range(len(loops)), [_LOOP_STYLE[loop][2] for loop in loops])
        ax.set_xlim(-0.6, len(loops) - 0.4)
        ax.set_yscale("log")
        ax.set_ylabel(f"final {label}")
        ax.set_title(f"final {label.split()[0]} error by loop (bar: median, dashed: target)")
    fig.tight_layout()
    return _save(fig, path_png)
