"""Meshcat as the command line serves it: on localhost only unless ``--meshcat-host`` says
otherwise, a replay-only server for ``--html`` that nobody is pointed to, ``--wait`` that never
blocks without a terminal, and the camera framing the gripper and the object
(:mod:`drake_dxgrip.visualization`)."""

from __future__ import annotations

import io
import ipaddress
import math
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import drake_dxgrip.visualization as visualization

ROOT = Path(__file__).resolve().parents[1]


def listening_addresses(port: int) -> set[str] | None:
    """The local addresses of the TCP sockets listening on ``port`` (Linux' /proc/net/tcp and
    tcp6), None where /proc cannot tell."""
    found, readable = set(), False
    for name, family in (("/proc/net/tcp", socket.AF_INET), ("/proc/net/tcp6", socket.AF_INET6)):
        try:
            lines = Path(name).read_text().splitlines()[1:]
        except OSError:
            continue
        readable = True
        for line in lines:
            fields = line.split()
            local, state = fields[1], fields[3]
            address, hex_port = local.split(":")
            if state != "0A" or int(hex_port, 16) != port:  # 0A: LISTEN
                continue
            raw = bytes.fromhex(address)  # 32-bit words in host (little-endian) order
            raw = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
            found.add(socket.inet_ntop(family, raw))
    return found if readable else None


def is_loopback(address: str) -> bool:
    ip = ipaddress.ip_address(address)
    mapped = getattr(ip, "ipv4_mapped", None)
    return (mapped or ip).is_loopback


def non_loopback_addresses() -> set[str]:
    """IPv4 addresses of this machine other than the loopback ones (may be empty)."""
    found = set()
    try:
        found |= {info[4][0] for info in socket.getaddrinfo(socket.gethostname(), None,
                                                             socket.AF_INET)}
    except OSError:
        pass
    for probe in ("192.0.2.1", "10.255.255.255", "198.51.100.1"):  # no packet is sent
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.connect((probe, 9))
                found.add(s.getsockname()[0])
            except OSError:
                pass
    return {a for a in found if not is_loopback(a) and a != "0.0.0.0"}


def connects(address: str, port: int) -> bool:
    try:
        with socket.create_connection((address, port), timeout=2.0):
            return True
    except OSError:
        return False


@pytest.fixture
def made(monkeypatch):
    """Every Meshcat the command line makes, with the arguments it was made with (the
    instances stay alive, and listening, until the test ends)."""
    calls = []
    real = visualization.make_meshcat

    def recording(host=visualization.LOCALHOST, port=None):
        meshcat = real(host, port)
        calls.append({"host": host, "port": port, "meshcat": meshcat})
        return meshcat

    monkeypatch.setattr(visualization, "make_meshcat", recording)
    return calls


def assert_local_only(meshcat):
    port = meshcat.port()
    addresses = listening_addresses(port)
    if addresses is not None:
        assert addresses and all(is_loopback(a) for a in addresses), \
            f"Meshcat on port {port} listens on {addresses}"
    assert connects("127.0.0.1", port)
    for address in non_loopback_addresses():
        assert not connects(address, port), f"Meshcat answers on {address}:{port}"


def test_meshcat_listens_on_localhost_only(dxgrip, made):
    rc, out, err = dxgrip("simulate", "--meshcat", "--duration", "0.2", "--quiet")
    assert rc == 0, err
    (call,) = made
    assert call["host"] == "localhost"
    meshcat = call["meshcat"]
    assert f"Meshcat: http://localhost:{meshcat.port()}\n" in err
    assert "every interface" not in err
    assert_local_only(meshcat)


def test_drake_default_would_listen_on_every_interface():
    """Why make_meshcat exists: Drake's own default host is every interface (this fails, and
    the workaround can go, once Drake defaults to localhost)."""
    from pydrake.geometry import MeshcatParams

    assert MeshcatParams().host in visualization.ALL_INTERFACES


def test_html_alone_makes_a_local_replay_server_nobody_is_told_of(dxgrip, made, tmp_path):
    html = tmp_path / "replay.html"
    rc, out, err = dxgrip("simulate", "--duration", "0.2", "--quiet", "--html", html)
    assert rc == 0, err
    (call,) = made
    # Drake 1.51 has no Meshcat without a server: an OS-chosen port on localhost.
    assert call["host"] == "localhost" and call["port"] == 0
    assert "Meshcat" not in err and "listening" not in err
    assert_local_only(call["meshcat"])
    assert html.read_text().startswith("<!DOCTYPE html>")


def test_no_meshcat_without_a_viewer_option(dxgrip, made):
    rc, out, err = dxgrip("simulate", "--duration", "0.1", "--quiet")
    assert rc == 0, err
    assert made == []


def test_meshcat_host_serves_where_it_says(dxgrip, made):
    rc, out, err = dxgrip("simulate", "--meshcat-host", "127.0.0.1", "--duration", "0.2",
                          "--quiet")
    assert rc == 0, err
    (call,) = made
    assert call["host"] == "127.0.0.1"
    port = call["meshcat"].port()
    assert f"Meshcat: http://127.0.0.1:{port}\n" in err
    addresses = listening_addresses(port)
    assert addresses is None or addresses == {"127.0.0.1"}


def _stop(*args, **kwargs):
    raise SystemExit(0)


class _FakeMeshcat:
    def __init__(self, url="http://localhost:7000"):
        self.url = url

    def web_url(self):
        return self.url


@pytest.mark.parametrize("host, note", [
    ("*", "(listening on every interface: anyone who can reach this machine can view and "
          "control it)"),
    ("0.0.0.0", "(listening on every interface"),
    ("192.0.2.7", "(listening on 192.0.2.7: reachable from other machines)"),
])
def test_an_exposed_meshcat_says_so(dxgrip, monkeypatch, host, note):
    # A stand-in: the test must not open a port to the network.
    seen = []
    monkeypatch.setattr(visualization, "make_meshcat",
                        lambda h="localhost", port=None: seen.append(h) or _FakeMeshcat())
    monkeypatch.setattr("drake_dxgrip.runs.simulate", _stop)
    rc, out, err = dxgrip("simulate", "--meshcat-host", host, "--quiet")
    assert seen == [host]
    assert note in err


@pytest.mark.parametrize("host, expected", [
    ("localhost", False), ("127.0.0.1", False), ("127.1.2.3", False), ("::1", False),
    ("*", True), ("0.0.0.0", True), ("::", True), ("192.0.2.7", True), ("myhost", True),
])
def test_exposed(host, expected):
    assert visualization.exposed(host) is expected


def test_a_host_meshcat_cannot_listen_on_is_a_one_line_error(dxgrip):
    rc, out, err = dxgrip("simulate", "--meshcat-host", "no.such.host.invalid", "--quiet")
    assert rc == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "DxGripError: Meshcat host 'no.such.host.invalid' is not a name or address" in err


def test_an_empty_host_is_refused_not_taken_for_every_interface(dxgrip, made):
    rc, out, err = dxgrip("simulate", "--meshcat-host", "", "--quiet")
    assert rc == 2 and err.count("\n") == 1
    assert "DxGripError: Meshcat host is empty" in err
    assert made == []  # refused before any server started


def test_a_host_of_another_machine_is_a_one_line_error(dxgrip):
    rc, out, err = dxgrip("simulate", "--meshcat-host", "192.0.2.123", "--quiet")  # TEST-NET-1
    assert rc == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert ("DxGripError: Meshcat could not listen on host '192.0.2.123' at any port from 7000 "
            "to 8000: Meshcat failed to open a websocket port.") in err


def test_meshcat_disabled_by_drake_allow_network_is_a_one_line_error(dxgrip, monkeypatch,
                                                                    tmp_path):
    monkeypatch.setenv("DRAKE_ALLOW_NETWORK", "none")
    rc, out, err = dxgrip("simulate", "--quiet", "--html", tmp_path / "x.html")
    assert rc == 2 and err.count("\n") == 1
    assert ("DxGripError: Meshcat is disabled by DRAKE_ALLOW_NETWORK='none': unset it, or list "
            "meshcat in it, to visualize") in err


# --------------------------------------------------------------------------- --wait


class _Terminal(io.StringIO):
    def __init__(self, typed="\n", interrupt=False):
        super().__init__(typed)
        self.interrupt = interrupt
        self.reads = 0

    def isatty(self):
        return True

    def readline(self, *args):
        self.reads += 1
        if self.interrupt:
            raise KeyboardInterrupt
        return super().readline(*args)


def test_wait_without_a_terminal_returns_at_once_and_says_so(dxgrip, made, monkeypatch):
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))  # not a tty, whatever runs pytest
    rc, out, err = dxgrip("simulate", "--wait", "--duration", "0.2", "--quiet")
    assert rc == 0, err
    (call,) = made  # --wait implies --meshcat
    url = call["meshcat"].web_url()
    assert f"Meshcat: not waiting: stdin is not a terminal; {url} closes now" in err


def test_wait_does_not_block_a_process_without_a_terminal():
    env = dict(os.environ, DXGRIP_TEST_MODE="1")
    done = subprocess.run(
        [sys.executable, "-m", "drake_dxgrip.cli", "simulate", "--wait", "--duration", "0.2",
         "--quiet"], stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=600,
        cwd=ROOT, env=env)
    assert done.returncode == 0, done.stderr
    assert "not waiting: stdin is not a terminal" in done.stderr


def test_wait_for_user_waits_for_enter():
    stream, stdin = io.StringIO(), _Terminal("\n")
    assert visualization.wait_for_user(_FakeMeshcat(), stdin=stdin, stream=stream)
    assert stdin.reads == 1
    assert stream.getvalue() == ("Meshcat: http://localhost:7000 stays open: press Enter (or "
                                 "Ctrl-C) to close it and exit\n")


def test_wait_for_user_ends_quietly_on_ctrl_c():
    stream, stdin = io.StringIO(), _Terminal(interrupt=True)
    assert visualization.wait_for_user(_FakeMeshcat(), stdin=stdin, stream=stream)
    assert stdin.reads == 1


# --------------------------------------------------------------------------- framing


def _station(name=None):
    from drake_dxgrip.runs import make_simulator
    from drake_dxgrip.scenario import StationScenario, load_named_station_scenario
    from drake_dxgrip.station import MakeDxGripStation, station_plant

    scenario = StationScenario() if name is None else load_named_station_scenario(name)
    diagram = MakeDxGripStation(scenario)
    simulator = make_simulator(diagram, scenario)
    plant = station_plant(diagram)
    return plant, plant.GetMyContextFromRoot(simulator.get_context())


class _CameraRecorder:
    def SetCameraPose(self, p_WC, p_WT):
        self.pose = (np.asarray(p_WC), np.asarray(p_WT))


@pytest.mark.parametrize("name", [None, "explore"])
def test_the_camera_frames_the_gripper_and_the_object(name):
    from pydrake.geometry import Meshcat

    plant, context = _station(name)
    p_WLo, p_WUp = visualization.station_bounding_box(plant, context)
    # The box holds the gripper (its flange housing at the world origin) and the object.
    p_WO = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("object")).translation()
    assert np.all(p_WLo <= p_WO) and np.all(p_WO <= p_WUp)
    assert np.all(p_WLo <= 0.0) and np.all(0.0 <= p_WUp)
    extent = np.linalg.norm(p_WUp - p_WLo)
    assert 0.1 < extent < 0.4  # the DxGrip-II is some 15 cm long

    recorder = _CameraRecorder()
    p_WC, p_WT = visualization.frame_station(recorder, plant, context)
    np.testing.assert_allclose(recorder.pose[0], p_WC)
    np.testing.assert_allclose(p_WT, 0.5 * (p_WLo + p_WUp))
    # Every corner of the box is inside the cone of the vertical field of view (so inside the
    # view of a landscape window), seen from in front of the jaws and above them.
    fov = math.radians(Meshcat.PerspectiveCamera().fov)
    view = (p_WT - p_WC) / np.linalg.norm(p_WT - p_WC)
    for corner in np.array(np.meshgrid(*zip(p_WLo, p_WUp))).reshape(3, -1).T:
        d = corner - p_WC
        assert math.acos(d @ view / np.linalg.norm(d)) < fov / 2
    elevation = math.degrees(math.asin(-view[2]))
    assert elevation == pytest.approx(visualization.VIEW_ELEVATION_DEG)
    x_WF = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("flange")).rotation().matrix()
    assert (p_WC - p_WT) @ x_WF[:, 0] > 0  # in front of the jaws
    # ... and filling it: the box's circumscribed sphere just fits.
    radius = 0.5 * extent
    assert np.linalg.norm(p_WC - p_WT) == pytest.approx(radius / math.sin(fov / 2))
