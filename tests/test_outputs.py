"""drake_dxgrip.outputs: output paths checked before the work, files written atomically, one
failed output not losing the others."""

import os
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
import trimesh

from drake_dxgrip.errors import DxGripError, OutputError
from drake_dxgrip.outputs import (
    KINDS,
    MESH_SUFFIXES,
    Outputs,
    check_output_path,
    write_atomically,
)


def _listing(folder):
    return sorted(p.name for p in folder.iterdir())


def test_output_error_is_a_project_error():
    assert issubclass(OutputError, DxGripError)


@pytest.mark.parametrize("kind, good, bad", [
    ("json", "plan.json", "plan.yaml"),
    ("png", "plot.PNG", "plot.pdf"),
    ("html", "replay.html", "replay.txt"),
    ("npz", "recon.npz", "recon.npy"),
    ("mesh", "recon.obj", "recon.gltf"),  # glTF writes its buffers as further files
])
def test_the_extension_must_be_the_kind_of_file_written(tmp_path, kind, good, bad):
    assert check_output_path(tmp_path / good, kind, "--x") == tmp_path / good
    with pytest.raises(OutputError) as info:
        check_output_path(tmp_path / bad, kind, "--x")
    message = str(info.value)
    assert f"has the extension '.{bad.rsplit('.', 1)[1]}'" in message
    assert KINDS[kind][0] in message and KINDS[kind][1][0] in message
    assert message.startswith(f"--x '{tmp_path / bad}'")


def test_a_path_without_the_npz_suffix_is_refused_not_renamed(tmp_path):
    # numpy.savez("r1") writes r1.npz: the user would look for r1 and not find it.
    with pytest.raises(OutputError, match=r"--out 'r1' has no extension, but a numpy \.npz "
                                          r"archive is written there: give a path ending in "
                                          r"\.npz; numpy would write 'r1\.npz', not 'r1'"):
        check_output_path("r1", "npz", "--out")
    with pytest.raises(OutputError, match=r"give a path ending in \.json$"):
        check_output_path("r1", "json", "--out")
    with pytest.raises(OutputError, match=r"ending in \.obj, \.stl, \.ply, \.off or \.glb$"):
        check_output_path("r1", "mesh", "--mesh")


def test_bad_places_are_refused_with_the_reason(tmp_path):
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("x")
    with pytest.raises(OutputError, match=r"--out '.*adir' is a directory: give a file name "
                                          r"ending in \.json \(e\.g\. '.*adir/out\.json'\)"):
        check_output_path(tmp_path / "adir", "json", "--out")
    with pytest.raises(OutputError, match=r"the directory '.*nodir' does not exist \(create it "
                                          r"first\)$"):
        check_output_path(tmp_path / "nodir" / "plan.json", "json", "--out")
    with pytest.raises(OutputError, match=r"'.*afile' is not a directory$"):
        check_output_path(tmp_path / "afile" / "plan.json", "json", "--out")
    with pytest.raises(OutputError, match="is empty"):
        check_output_path("", "png", "--plot")
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    with pytest.raises(OutputError, match="exists and is not a regular file"):
        check_output_path(fifo, "json", "--out")
    assert _listing(tmp_path) == ["adir", "afile", "pipe.json"]  # nothing left by the checks


def test_a_path_through_a_directory_that_may_not_be_searched_is_refused(tmp_path,
                                                                         monkeypatch):
    def deny(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "stat", deny)
    with pytest.raises(OutputError, match=r"^--out '.*plan\.json': cannot reach it: Permission "
                                          r"denied \(.*plan\.json\)$"):
        check_output_path(tmp_path / "plan.json", "json", "--out")


def test_a_relative_missing_directory_is_named_as_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(OutputError, match=r"^--html 'out/x\.html': the directory 'out' does "):
        check_output_path("out/x.html", "html", "--html")


_READ_ONLY_CHECK = """
import sys
from drake_dxgrip.errors import OutputError
from drake_dxgrip.outputs import check_output_path
try:
    check_output_path(sys.argv[1], "json", "--out")
except OutputError as exc:
    print(exc)
"""


def test_a_read_only_directory_is_refused():
    # Not in pytest's tmp_path: its parents are private to the user running the tests.
    tmp_path = Path(tempfile.mkdtemp(prefix="dxgrip-test-"))
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    target = str(ro / "plan.json")
    try:
        if os.geteuid() != 0:
            with pytest.raises(OutputError) as info:
                check_output_path(target, "json", "--out")
            message = str(info.value)
        else:  # root writes anywhere: ask as nobody, who cannot write in ro
            setpriv = shutil.which("setpriv")
            if setpriv is None:
                pytest.skip("running as root (who may write in a read-only directory) and "
                            "without setpriv to check as another user")
            tmp_path.chmod(0o755)
            run = subprocess.run([setpriv, "--reuid=nobody", "--regid=nogroup",
                                  "--clear-groups", sys.executable, "-c", _READ_ONLY_CHECK,
                                  target], capture_output=True, text=True, timeout=120,
                                 cwd="/")
            if run.returncode != 0 and "Error" in run.stderr and "import" in run.stderr:
                pytest.skip(f"nobody cannot import drake_dxgrip here: {run.stderr[-300:]}")
            assert run.returncode == 0, run.stderr
            message = run.stdout.strip()
    finally:
        ro.chmod(0o755)
        shutil.rmtree(tmp_path)
    assert message == (f"--out '{target}': cannot write in the directory '{ro}' "
                       "(Permission denied)")


def test_an_unwritable_directory_is_refused_whoever_runs_the_check(tmp_path, monkeypatch):
    # What a read-only file system or a directory of another user gives, for root too.
    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    with pytest.raises(OutputError, match=r"cannot write in the directory '.*' \(Permission "
                                          r"denied\)$"):
        check_output_path(tmp_path / "plot.png", "png", "--plot")


def test_an_input_is_never_an_output(tmp_path, monkeypatch):
    scenario = tmp_path / "mine.json"  # JSON is YAML: a scenario may be a .json file
    scenario.write_text("{}")
    inputs = [("scenario file", scenario)]
    monkeypatch.chdir(tmp_path)
    for spelling in ("mine.json", "./mine.json", str(scenario), f"../{tmp_path.name}/mine.json"):
        with pytest.raises(OutputError, match=r"is the scenario file this command reads: "
                                              r"refusing to overwrite an input"):
            check_output_path(spelling, "json", "--out", inputs)
    os.symlink(scenario, tmp_path / "link.json")
    with pytest.raises(OutputError, match="refusing to overwrite an input"):
        check_output_path("link.json", "json", "--out", inputs)
    # Even with the wrong extension for the output, the input is what the user must hear of.
    yaml_input = tmp_path / "mine.yaml"
    yaml_input.write_text("{}")
    with pytest.raises(OutputError, match="is the scenario file this command reads"):
        check_output_path("mine.yaml", "json", "--out", [("scenario file", yaml_input)])
    assert scenario.read_text() == "{}"
    assert check_output_path("other.json", "json", "--out", inputs) == tmp_path / "other.json"


def test_write_atomically_writes_the_whole_file_with_the_usual_mode(tmp_path):
    target = tmp_path / "plan.json"
    umask = os.umask(0o022)
    try:
        assert write_atomically(target, lambda p: p.write_text('{"a": 1}')) == target
    finally:
        os.umask(umask)
    assert target.read_text() == '{"a": 1}'
    assert stat.S_IMODE(target.stat().st_mode) == 0o644
    target.chmod(0o600)  # an existing file keeps its mode
    write_atomically(target, lambda p: p.write_text('{"a": 2}'))
    assert target.read_text() == '{"a": 2}' and stat.S_IMODE(target.stat().st_mode) == 0o600
    assert _listing(tmp_path) == ["plan.json"]


@pytest.mark.parametrize("error", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_a_failing_writer_leaves_no_half_file_and_no_temporary(tmp_path, error):
    def half(p):
        with open(p, "w") as f:
            f.write('{"half": ')
            f.flush()
            raise error

    new = tmp_path / "new.json"
    with pytest.raises(type(error)):
        write_atomically(new, half)
    assert _listing(tmp_path) == []
    old = tmp_path / "old.json"
    old.write_text('{"old": true}')
    with pytest.raises(type(error)):
        write_atomically(old, half)
    assert old.read_text() == '{"old": true}'
    assert _listing(tmp_path) == ["old.json"]


def test_writers_see_the_extension_of_the_target(tmp_path):
    # numpy, matplotlib and trimesh choose the format (or a suffix) from the name.
    seen = []
    write_atomically(tmp_path / "r.npz", lambda p: (seen.append(p.suffix),
                                                   np.savez(p, a=np.arange(3))))
    assert seen == [".npz"] and _listing(tmp_path) == ["r.npz"]
    assert np.load(tmp_path / "r.npz")["a"].tolist() == [0, 1, 2]


def test_a_link_is_written_through(tmp_path):
    real = tmp_path / "real.png"
    real.write_bytes(b"old")
    os.symlink(real, tmp_path / "link.png")
    write_atomically(tmp_path / "link.png", lambda p: p.write_bytes(b"new"))
    assert (tmp_path / "link.png").is_symlink() and real.read_bytes() == b"new"


@pytest.mark.parametrize("suffix", MESH_SUFFIXES)
def test_every_mesh_suffix_is_one_file_trimesh_writes(tmp_path, suffix):
    mesh = trimesh.creation.icosphere(subdivisions=1, radius=0.03)
    write_atomically(tmp_path / f"m{suffix}", lambda p: mesh.export(p))
    assert _listing(tmp_path) == [f"m{suffix}"]
    assert (tmp_path / f"m{suffix}").stat().st_size > 100


def test_outputs_writes_the_others_when_one_fails(tmp_path, capsys):
    outputs = Outputs("explore")
    outputs.add("--out", tmp_path / "r.npz", "npz")
    outputs.add("--mesh", tmp_path / "r.obj", "mesh")
    outputs.add("--plot", tmp_path / "r.png", "png")
    assert outputs.add("--html", None, "html") is None

    def fail(p):
        p.write_bytes(b"half a mesh")
        raise RuntimeError("trimesh could not\nexport it")

    assert outputs.write("--out", lambda p: np.savez(p, a=1))
    assert not outputs.write("--mesh", fail)
    assert outputs.write("--plot", lambda p: p.write_bytes(b"png"))
    assert not outputs.write("--html", lambda p: p.write_text("never"))  # not asked for
    assert _listing(tmp_path) == ["r.npz", "r.png"]
    assert outputs.path("--out") == str(tmp_path / "r.npz") and outputs.path("--mesh") is None
    assert outputs.failed == [f"--mesh '{tmp_path / 'r.obj'}': RuntimeError: trimesh could "
                              "not\nexport it"]
    err = capsys.readouterr().err
    assert err == (f"dxgrip explore: could not write --mesh '{tmp_path / 'r.obj'}': "
                   "RuntimeError: trimesh could not export it\n")


def test_outputs_refuses_one_path_for_two_outputs(tmp_path):
    outputs = Outputs("explore")
    outputs.add("--plot", tmp_path / "r.png", "png")
    with pytest.raises(OutputError, match=r"^--diagram '.*r\.png' is also the path of --plot: "
                                          r"give each output its own file$"):
        outputs.add("--diagram", tmp_path / "sub" / ".." / "r.png", "png")
