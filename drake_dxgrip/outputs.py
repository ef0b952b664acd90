"""Output files: every path checked before the work starts, every file written atomically.

A command that simulates for minutes must not lose its work to an output path that could have
been refused at once, nor leave half a file behind when a write fails.  So

- :func:`check_output_path` refuses, with an :class:`~drake_dxgrip.errors.OutputError` that
  names the option and the path, a path whose extension is not the kind of file written there
  (``.json`` for a plan, ``.png`` for a plot, ``.html`` for a replay, ``.npz`` for a
  reconstruction, one of :data:`MESH_SUFFIXES` for a mesh; numpy, for one, would silently
  write ``r1.npz`` for ``r1``), a directory given as the path, something that is not a regular
  file (``/dev/null``), a missing directory, a directory it cannot write in (it tries), and an
  input of the same command (``dxgrip plan mine.yaml --out mine.yaml``);
- :func:`write_atomically` has the writer fill a temporary file in the target's directory
  (same extension, so that numpy, trimesh and matplotlib see the right format) and renames it
  over the target (:func:`os.replace`): the target is the old file or the whole new one, and a
  failed writer leaves neither a half file nor the temporary;
- :class:`Outputs` does both for one command: :meth:`Outputs.add` each output before the
  work, :meth:`Outputs.write` each after it -- a failure is reported on stderr and the other
  outputs are still written, so that the command can still print its summary (and then exit
  non-zero).

The module imports nothing of the project but its errors (layer 0), so that the library's own
writers (:func:`drake_dxgrip.runs.save_reconstruction`) write atomically too.
"""

from __future__ import annotations

import os
import stat
import sys
import tempfile
import traceback
from collections.abc import Callable, Iterable
from pathlib import Path

from drake_dxgrip.errors import OutputError

__all__ = [
    "KINDS",
    "MESH_SUFFIXES",
    "Outputs",
    "check_output_path",
    "write_atomically",
]

#: Mesh formats that trimesh writes as one file without extra packages.
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb")

#: Output kinds: what is written (for messages) and the extensions it may have, the usual first.
KINDS: dict[str, tuple[str, tuple[str, ...]]] = {
    "json": ("a JSON file", (".json",)),
    "png": ("a PNG image", (".png",)),
    "html": ("an HTML page", (".html", ".htm")),
    "npz": ("a numpy .npz archive", (".npz",)),
    "table": ("a table (CSV or Parquet)", (".csv", ".parquet")),
    "mesh": ("a mesh", MESH_SUFFIXES),
}


def check_output_path(path, kind: str, option: str = "output",
                      inputs: Iterable[tuple[str, object]] = ()) -> Path:
    """Check that a file of ``kind`` can be written at ``path``, before any work is done.

    Parameters
    ----------
    path : str or Path
    kind : str
        A key of :data:`KINDS`.
    option : str
        How the user gave the path, for messages (``--out``).
    inputs : iterable of (str, str or Path)
        The command's input files as (what, path), e.g. ``("scenario file", "mine.yaml")``:
        an output that is one of them is refused.

    Returns
    -------
    Path
        The file that will be written: ``path`` with ``~`` expanded and symbolic links
        resolved (a link is written through, not replaced).

    Raises
    ------
    OutputError
        The path cannot or must not be written; the message says why and what to give.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown output kind {kind!r}; the kinds are {', '.join(KINDS)}")
    text = str(path)
    try:
        return _check(text, kind, option, inputs)
    except OSError as exc:  # a directory on the way that may not be searched, ...
        where = f" ({exc.filename})" if exc.filename else ""
        raise OutputError(f"{option} {text!r}: cannot reach it: {exc.strerror or exc}"
                          f"{where}") from exc


def _check(text: str, kind: str, option: str, inputs) -> Path:
    noun, suffixes = KINDS[kind]
    if not text.strip():
        raise OutputError(f"{option} is empty: give a file name ending in {suffixes[0]}")
    given = Path(text).expanduser()
    target = Path(os.path.realpath(given))
    for what, input_path in inputs:
        if input_path is not None and _same_file(target, Path(input_path).expanduser()):
            raise OutputError(f"{option} {text!r} is the {what} this command reads: refusing "
                              f"to overwrite an input; give another path")
    if given.is_dir():
        raise OutputError(f"{option} {text!r} is a directory: give a file name ending in "
                          f"{suffixes[0]} (e.g. {str(given / ('out' + suffixes[0]))!r})")
    suffix = given.suffix.lower()
    if suffix not in suffixes:
        allowed = _either(suffixes)
        got = f"the extension {given.suffix!r}" if given.suffix else "no extension"
        note = (f"; numpy would write {text + '.npz'!r}, not {text!r}"
                if kind == "npz" and not given.suffix else "")
        raise OutputError(f"{option} {text!r} has {got}, but {noun} is written there: give a "
                          f"path ending in {allowed}{note}")
    if target.exists() and not target.is_file():
        raise OutputError(f"{option} {text!r} exists and is not a regular file; give a file "
                          f"name ending in {suffixes[0]}")
    parent = target.parent
    shown = str(parent if given.is_symlink() else given.parent)  # as the user wrote it
    if not parent.exists():
        raise OutputError(f"{option} {text!r}: the directory {shown!r} does not exist "
                          f"(create it first)")
    if not parent.is_dir():
        raise OutputError(f"{option} {text!r}: {shown!r} is not a directory")
    try:
        fd, probe = tempfile.mkstemp(dir=parent, prefix=".dxgrip-check-")
    except OSError as exc:
        raise OutputError(f"{option} {text!r}: cannot write in the directory {shown!r} "
                          f"({exc.strerror or exc})") from exc
    os.close(fd)
    os.unlink(probe)
    return target


def write_atomically(path, writer: Callable[[Path], object]) -> Path:
    """Write the file ``path`` with ``writer(temporary_path)`` and rename it into place.

    The temporary file is in ``path``'s directory and has its extension (numpy, trimesh and
    matplotlib choose the format from it); once ``writer`` returns, it is flushed to disk and
    renamed over ``path`` (:func:`os.replace`, atomic on POSIX and Windows), with the mode a
    new file gets (or the old file's).  If ``writer`` raises, the temporary file is removed and
    ``path`` is left as it was.  A symbolic link is written through, not replaced.

    Parameters
    ----------
    path : str or Path
    writer : callable(Path)
        Writes the whole file at the path it is given (it may open it for writing; it exists,
        empty).

    Returns
    -------
    Path
        The file written (links resolved).
    """
    given = Path(path).expanduser()
    target = Path(os.path.realpath(given))
    fd, name = tempfile.mkstemp(dir=target.parent, prefix=f".{given.stem}-",
                                suffix=given.suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        writer(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, _new_file_mode(target))
        os.replace(tmp, target)
    except BaseException:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        raise
    return target


class Outputs:
    """The output files of one command: checked before the work, written atomically after.

    Parameters
    ----------
    command : str
        For messages (``dxgrip explore: ...``).
    inputs : iterable of (str, str or Path or None)
        The command's input files as (what, path); None entries are skipped.  No output may be
        one of them.
    debug : bool
        Print the traceback of a failed write, not only its one line.

    Used as::

        outputs = Outputs("plan", inputs=[("scenario file", "mine.yaml")])
        outputs.add("--out", args.out, "json")       # OutputError now: before the work
        ...                                          # the work
        outputs.write("--out", lambda p: p.write_text(text))   # False, and said, on failure
        return 1 if outputs.failed else 0
    """

    def __init__(self, command: str, inputs: Iterable[tuple[str, object]] = (), *,
                 debug: bool = False):
        self.command = command
        self.inputs = [(what, p) for what, p in inputs if p is not None]
        self.debug = debug
        #: option -> the path as the user gave it, for every output added.
        self.paths: dict[str, str] = {}
        self._targets: dict[str, Path] = {}
        #: option -> the path as given, for every output written.
        self.written: dict[str, str] = {}
        #: One line per failed write: ``--mesh 'r.obj': PermissionError: ...``.
        self.failed: list[str] = []

    def add(self, option: str, path, kind: str) -> Path | None:
        """Check the output ``option`` (None: not asked for) with :func:`check_output_path`,
        and that no other output of the command has the same path.  Returns the file that will
        be written, or None.  Raises :class:`OutputError`."""
        if path is None:
            return None
        target = check_output_path(path, kind, option, self.inputs)
        for other, other_target in self._targets.items():
            if other_target == target:
                raise OutputError(f"{option} {str(path)!r} is also the path of {other}: give "
                                  f"each output its own file")
        self.paths[option] = str(path)
        self._targets[option] = target
        return target

    def write(self, option: str, writer: Callable[[Path], object]) -> bool:
        """Write the output ``option`` atomically with ``writer(path)``; False if it was not
        asked for or its write failed.  A failure is said on stderr and remembered in
        :attr:`failed`; nothing of the file is left."""
        if option not in self.paths:
            return False
        try:
            write_atomically(self.paths[option], writer)
        except Exception as exc:  # any failure of one output must not lose the others
            line = f"{option} {self.paths[option]!r}: {type(exc).__name__}: {exc}"
            self.failed.append(line)
            if self.debug:
                traceback.print_exc(file=sys.stderr)
            print(f"dxgrip {self.command}: could not write {_one_line(line)}", file=sys.stderr)
            return False
        self.written[option] = self.paths[option]
        return True

    def path(self, option: str) -> str | None:
        """The path of ``option`` if it was written, else None (for summaries)."""
        return self.written.get(option)


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist
        return Path(os.path.realpath(a)) == Path(os.path.realpath(b))


def _new_file_mode(target: Path) -> int:
    """The old file's permission bits, or those ``open(path, "w")`` would give a new one."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def _either(items) -> str:
    """``.a``, ``.a or .b``, ``.a, .b or .c``."""
    items = list(items)
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " or " + items[-1]


def _one_line(text: str) -> str:
    return " ".join(part.strip() for part in text.splitlines() if part.strip())
