"""Meshcat for the station: a server that listens on this machine only unless told otherwise
(:func:`make_meshcat`), a camera that frames the gripper and the object (:func:`frame_station`)
and a live viewer kept open until the user is done with it (:func:`wait_for_user`).

Why :func:`make_meshcat` and not ``Meshcat()``: Drake's ``MeshcatParams.host`` defaults to
``"*"``, every network interface, although ``web_url()`` then prints ``localhost`` (measured
with Drake 1.51.1: ``*:7000`` in ``ss -ltn``), so anyone who can reach the machine can watch
and drive the viewer.  Here the default is ``localhost``.

Units are SI (metres); frames in names (``p_WT`` is the camera target T in the world W).
"""

from __future__ import annotations

import logging
import math
import os
import socket
import sys

import numpy as np

from drake_dxgrip.errors import DxGripError

#: The host :func:`make_meshcat` listens on unless told otherwise.
LOCALHOST = "localhost"

#: The framing camera's direction (:func:`frame_station`): turned this far (degrees) about the
#: world's vertical from the gripper's reach, so that the view crosses the jaws obliquely (the
#: object between the pads, the jaws' offset across the view, not along it) ...
VIEW_AZIMUTH_DEG = 40.0
#: ... and raised this far above the horizon, about Meshcat's own default (18 degrees): looking
#: down more steeply shows the seams of Meshcat's background cube.
VIEW_ELEVATION_DEG = 20.0

#: Hosts that mean every interface (Drake's ``"*"``, and the usual IPv4 / IPv6 wildcards).
ALL_INTERFACES = ("*", "0.0.0.0", "::")


def make_meshcat(host: str = LOCALHOST, port: int | None = None):
    """A ``pydrake.geometry.Meshcat`` listening on ``host`` (this machine only by default).

    Parameters
    ----------
    host : str
        ``"localhost"``, an address or a host name of this machine; ``"*"`` (or ``0.0.0.0``)
        listens on every interface, which lets anyone who can reach the machine see and control
        the viewer.
    port : int, optional
        The HTTP port: None takes the first free one from 7000 (Drake's default, what a user
        bookmarks), 0 one the operating system picks.

    Raises
    ------
    DxGripError
        Meshcat could not listen there (no such host, the port taken, or Meshcat disabled by
        ``DRAKE_ALLOW_NETWORK``); the message names the host and port.
    """
    from pydrake.geometry import Meshcat, MeshcatParams

    if not host:  # Drake would take "" for its default, every interface
        raise DxGripError("Meshcat host is empty: give a name or address of this machine, or "
                          "'*' for every interface")
    if host not in ALL_INTERFACES:
        # Drake would look the name up again for each port it tries (7000 to 8000): some
        # minutes for a name that does not resolve.
        try:
            socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
        except (OSError, UnicodeError) as exc:
            raise DxGripError(f"Meshcat host {host!r} is not a name or address this machine "
                              f"can look up: {exc}") from exc
    params = MeshcatParams(host=host)
    if port is not None:
        params.port = int(port)
    # Drake logs its own "listening at http://localhost:PORT" line at info level, even for a
    # server that listens on every interface and for a replay-only one: the command line says
    # what the user needs instead.
    logger = logging.getLogger("drake")  # pydrake routes Drake's C++ log here
    level = logger.level
    logger.setLevel(max(level, logging.WARNING))
    try:
        return Meshcat(params)
    except RuntimeError as exc:
        if "DRAKE_ALLOW_NETWORK" in str(exc):
            raise DxGripError(
                f"Meshcat is disabled by DRAKE_ALLOW_NETWORK="
                f"{os.environ.get('DRAKE_ALLOW_NETWORK', '')!r}: unset it, or list meshcat in "
                f"it, to visualize") from exc
        where = ("any port from 7000 to 8000" if port is None else
                 "a port the system picks" if port == 0 else f"port {port}")
        raise DxGripError(f"Meshcat could not listen on host {host!r} at {where}: {exc} "
                          f"(the host must be a name or address of this machine, or '*')"
                          ) from exc
    finally:
        logger.setLevel(level)


def exposed(host: str) -> bool:
    """Whether a Meshcat on ``host`` can be reached from other machines (anything but the
    loopback names and addresses)."""
    return not (host == LOCALHOST or host.startswith("127.") or host == "::1")


def station_bounding_box(plant, plant_context) -> tuple[np.ndarray, np.ndarray]:
    """The world-aligned box around every illustration geometry of ``plant`` (the gripper and
    the object) in the configuration of ``plant_context``.

    Returns
    -------
    p_WLo, p_WUp : (3,) float
        Its lower and upper corners in the world, metres.
    """
    from pydrake.geometry import Role

    query = plant.get_geometry_query_input_port().Eval(plant_context)
    corners = []
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    for geometry_id in query.inspector().GetAllGeometryIds(Role.kIllustration):
        obb = query.ComputeObbInWorld(geometry_id)  # None for a half space: unbounded
        if obb is None:
            continue
        X_WB = obb.pose()  # the box frame B in the world
        corners.extend(X_WB.multiply((signs * obb.half_width()).T).T)
    if not corners:
        raise DxGripError("the plant has no bounded illustration geometry to frame")
    corners = np.asarray(corners)
    return corners.min(axis=0), corners.max(axis=0)


def frame_station(meshcat, plant, plant_context, *, fov_deg: float | None = None) -> tuple:
    """Point Meshcat's default camera at the gripper and the object so that the box of
    :func:`station_bounding_box` fills the view (the live viewer and ``StaticHtml()`` replays
    alike; the user's mouse takes over from there).

    The camera looks at the box's centre T from in front of the jaws: from the flange's reach
    direction x_F (taken horizontal) turned :data:`VIEW_AZIMUTH_DEG` about the world's
    vertical, raised :data:`VIEW_ELEVATION_DEG` above the horizon.  Its distance puts the
    box's circumscribed sphere (radius R) just inside the vertical field of view:
    ``R / sin(fov / 2)``.

    Parameters
    ----------
    meshcat : pydrake.geometry.Meshcat
    plant : MultibodyPlant
        The station's plant (finalized, connected to its SceneGraph); it must have a body
        named ``flange`` (the DxGrip-II's).
    plant_context : Context
        The plant's context in the configuration to frame (the start of a run).
    fov_deg : float, optional
        The camera's vertical field of view; default Meshcat's default perspective camera's.

    Returns
    -------
    p_WC, p_WT : (3,) float
        The camera position C and target T in the world, metres.
    """
    from pydrake.geometry import Meshcat

    if fov_deg is None:
        fov_deg = Meshcat.PerspectiveCamera().fov
    p_WLo, p_WUp = station_bounding_box(plant, plant_context)
    p_WT = 0.5 * (p_WLo + p_WUp)
    radius = 0.5 * float(np.linalg.norm(p_WUp - p_WLo))
    X_WF = plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName("flange"))
    x_WF = np.array(X_WF.rotation().matrix()[:, 0])  # a copy: col(0) of a temporary dangles
    heading = math.atan2(x_WF[1], x_WF[0]) if math.hypot(x_WF[0], x_WF[1]) > 1e-6 else 0.0
    azimuth = heading + math.radians(VIEW_AZIMUTH_DEG)
    elevation = math.radians(VIEW_ELEVATION_DEG)
    u_W = np.array([math.cos(elevation) * math.cos(azimuth),  # unit, from T towards C
                    math.cos(elevation) * math.sin(azimuth), math.sin(elevation)])
    p_WC = p_WT + radius / math.sin(math.radians(fov_deg) / 2.0) * u_W
    meshcat.SetCameraPose(p_WC, p_WT)
    return p_WC, p_WT


def wait_for_user(meshcat, *, stdin=None, stream=None) -> bool:
    """Keep the live ``meshcat`` open until the user presses Enter or Ctrl-C, as Drake's
    examples do (C++ ``MaybePauseForUser``); without a terminal on stdin (a pipe, a batch
    job, a test), say so and return at once rather than block forever.

    Parameters
    ----------
    meshcat : pydrake.geometry.Meshcat
    stdin, stream : file, optional
        Where to read the key and write the messages (``sys.stdin``, ``sys.stderr``).

    Returns
    -------
    bool
        Whether it waited.
    """
    stdin = sys.stdin if stdin is None else stdin
    stream = sys.stderr if stream is None else stream
    url = meshcat.web_url()
    if stdin is None or not getattr(stdin, "isatty", lambda: False)():
        print(f"Meshcat: not waiting: stdin is not a terminal; {url} closes now",
              file=stream, flush=True)
        return False
    print(f"Meshcat: {url} stays open: press Enter (or Ctrl-C) to close it and exit",
          file=stream, flush=True)
    try:
        stdin.readline()
    except (KeyboardInterrupt, EOFError):
        print(file=stream, flush=True)
    return True
