"""What the ``dxgrip`` command line shows a person: the progress display (tqdm), JSON that
keeps vectors and pose matrices on one line, and the text summaries with units."""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time


class Progress:
    """The progress of a long command on stderr, drawn by tqdm: ``progress(done, total,
    message)`` (``total`` may change from call to call: the planner learns its number of
    pieces as it goes); ``close()`` at the end.

    On a terminal, one bar redrawn in place, as wide as the terminal (tqdm's
    ``dynamic_ncols``).  Elsewhere (a log file, a pipe, CI) a plain line at 0 %, at each
    further quarter of the work and at the end, at most :attr:`LOG_COLUMNS` wide: a few lines
    for a whole run, not one per update, and no carriage returns.
    """

    LOG_COLUMNS = 80
    LOG_STEPS = 4
    FORMAT = "{desc}: {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}{postfix}]"

    def __init__(self, enabled: bool, desc: str = "dxgrip", stream=None):
        self.enabled = enabled
        self.desc = desc
        self.stream = sys.stderr if stream is None else stream
        self.bar = None
        self.logged = -1  # the last quarter written as a line
        self.last = None  # (done, total, message) of the last call
        self.pending = False
        self.start = time.monotonic()
        if enabled and self.stream.isatty():
            from tqdm import tqdm

            try:  # the terminal's width, followed as it changes
                os.get_terminal_size(self.stream.fileno())
                width = {"dynamic_ncols": True}
            except (AttributeError, OSError, ValueError):  # a terminal of unknown width
                width = {"ncols": shutil.get_terminal_size().columns - 1}
            self.bar = tqdm(total=1.0, desc=desc, file=self.stream, bar_format=self.FORMAT,
                            mininterval=0.2, leave=True, **width)

    def __call__(self, done: float, total: float, message: str = "") -> None:
        if not self.enabled:
            return
        total = float(total) if total > 0 else 1.0
        done = min(max(float(done), 0.0), total)
        self.last = (done, total, message)
        if self.bar is not None:
            self.bar.total = total
            self.bar.set_postfix_str(message, refresh=False)
            self.bar.update(done - self.bar.n)
            return
        step = int(self.LOG_STEPS * done / total)
        self.pending = step <= self.logged  # this call's state is not on a line
        if not self.pending:
            self.logged = step
            self._line()

    def _line(self) -> None:
        from tqdm import tqdm

        done, total, message = self.last
        print(tqdm.format_meter(done, total, time.monotonic() - self.start,
                                ncols=self.LOG_COLUMNS, prefix=self.desc, ascii=True,
                                postfix=message, bar_format=self.FORMAT),
              file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        elif self.enabled and self.pending:
            self.pending = False
            self._line()  # where it stopped (a run that ended early)


def json_text(value, indent: int = 2) -> str:
    """``value`` as JSON for a reader: mappings and lists indented, but a list of plain values
    (a vector) on one line, and so a list of at most four such lists (a 4 x 4 pose matrix,
    a 3 x 3 rotation); a longer list of rows (a path) one row a line.  ``json.loads`` reads
    back the same value as from ``json.dumps``."""

    def plain(v):
        return isinstance(v, (list, tuple)) and not any(isinstance(x, (list, tuple, dict))
                                                        for x in v)

    def one_line(v):
        return not v or plain(v) or (len(v) <= 4 and all(plain(row) for row in v))

    def text(v, level):
        pad, inner = " " * (indent * level), " " * (indent * (level + 1))
        if isinstance(v, dict) and v:
            items = (f"{inner}{json.dumps(str(k))}: {text(x, level + 1)}" for k, x in v.items())
            return "{\n" + ",\n".join(items) + "\n" + pad + "}"
        if isinstance(v, (list, tuple)) and not one_line(v):
            return "[\n" + ",\n".join(inner + text(x, level + 1) for x in v) + "\n" + pad + "]"
        return json.dumps(v)

    return text(value, 0)


def wrote(files: dict) -> str:
    """``wrote PATH (what), ...`` for the files of ``{path: what}`` that were asked for, or
    "" if none was."""
    written = [f"{path} ({what})" for path, what in files.items() if path]
    return "wrote " + ", ".join(written) if written else ""


def explore_text(summary: dict) -> str:
    """``dxgrip explore``'s summary (``--json``'s keys) as a table with units; keys it does
    not know are shown as they are."""
    s = dict(summary)
    rows = []

    def take(*keys):
        return [s.pop(k, None) for k in keys]

    def seconds(t):
        return "never" if t is None else f"t = {t:.3f} s"

    scenario, spec = take("scenario", "object")
    rows += [("scenario", scenario), ("object", spec)]
    duration, wall, rate = take("duration_s", "wall_time_s", "realtime_rate")
    rows.append(("simulated", f"{duration:.2f} s in {wall:.2f} s of wall time"
                 + (f" ({rate:.2f}x real time)" if rate else "")))
    samples, coverage = take("samples", "coverage")
    rows.append(("samples", f"{samples} contact points, coverage {coverage:.3f} (0 to 1)"))
    degree, lam, weighting, count, residual, fit_warnings, fit_error = take(
        "degree", "regularization", "weighting", "fit_count", "residual_rms_m", "fit_warnings",
        "fit_error")
    if degree is not None:
        per = "direction cells" if weighting == "directions" else "samples"
        rows.append(("fit", f"degree {degree}, regularization {lam:.3g}, {count} {per}, "
                            f"residual rms {residual * 1e3:.3f} mm"))
    if fit_error:
        rows.append(("no fit", fit_error))
    mean, rms, rms_rel, max_err, hausdorff, hausdorff_rel = take(
        "mean_radius", "rms_radial_error", "rms_radial_error_rel", "max_radial_error",
        "hausdorff", "hausdorff_rel")
    if rms is not None:
        rows.append(("radial error", f"rms {rms * 1e3:.3f} mm ({rms_rel * 100:.2f} % of the "
                                     f"mean radius {mean * 1e3:.1f} mm), max "
                                     f"{max_err * 1e3:.3f} mm"))
        rows.append(("Hausdorff distance", f"{hausdorff * 1e3:.3f} mm "
                                           f"({hausdorff_rel * 100:.2f} %)"))
    (true_pose,) = take("true_pose_rms_radial_error_rel")
    if true_pose is not None:
        rows.append(("by the true pose", f"rms {true_pose * 100:.2f} % with the same samples "
                                         f"placed by the object's true pose (the coverage's "
                                         f"share; the rest is the pose estimate's)"))
    drift_p, drift_a = take("pose_drift_position_m", "pose_drift_angle_rad")
    if drift_p is not None:
        rows.append(("pose-estimate drift", f"{drift_p * 1e3:.2f} mm, "
                                            f"{math.degrees(drift_a):.2f} deg"))
    width, opening = take("object_width_m", "initial_separation_m")
    if width is not None and opening is not None:
        rows.append(("object and jaws", f"{width * 1e3:.1f} mm wide along the pad normal, jaws "
                                        f"started {opening * 1e3:.1f} mm apart"))
    established, failure, lost, beyond = take("grasp_established_at_s", "grasp_failure",
                                              "grasp_lost_at_s", "jaw_beyond_limits_at_s")
    if established is not None or failure:
        rows.append(("grasp established", seconds(established)))
    if failure:
        rows.append(("grasp failure", failure))
    rows.append(("grasp lost", seconds(lost)))
    rows.append(("jaws beyond their reach", "never" if beyond is None else f"from {beyond:.3f} s"))
    if fit_warnings:
        rows += [("fit warning", w) for w in fit_warnings]
    files = dict(zip(take("out", "mesh", "plot", "html"),
                     ("reconstruction, .npz", "mesh in O", "plot", "replay")))
    rows += [(key, value) for key, value in s.items()]  # any the table does not know
    rows.append(("files", wrote(files) or "none written"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def sweep_text(summary: dict) -> str:
    """``dxgrip sweep``'s table (a line per cell) and its summary per loop."""
    lines = [f"dxgrip sweep {summary['sweep']}: {summary['cells']} cells ({summary['ran']} run "
             f"on {summary['engine']} with {summary['workers']} workers, {summary['kept']} "
             f"kept from the table) in {summary['wall_time_s']:.0f} s"
             + (f", {summary['cells_per_minute']:.2f} cells/min" if summary["ran"] else "")]
    rows = summary["rows"]
    # The parameters that differ between cells, as columns (the rest are the same for all).
    from drake_dxgrip.sweep import PARAMETER_COLUMNS

    varied = [k for k, _ in PARAMETER_COLUMNS[1:]
              if len({r[k] for r in rows}) > 1 and k != "closed_loop"]
    width = {k: max(len(k), *(len(_cell(r[k])) for r in rows)) for k in varied}
    head = (f"{'cell':12s} " + "".join(f"{k:>{width[k]}s} " for k in varied)
            + f"{'loop':8s} {'status':10s} {'angle':>8s} {'contact':>8s} {'recon rms':>9s} "
              f"{'corr':>4s} {'s':>5s}")
    lines += ["", head, "-" * len(head)]

    def number(v, fmt, scale=None):
        return "-" if v is None else format(v if scale is None else v * scale, fmt)

    for r in rows:
        lines.append(f"{r['cell_id']:12s} "
                     + "".join(f"{_cell(r[k]):>{width[k]}s} " for k in varied)
                     + f"{r['closed_loop']:8s} "
                     f"{r['status']:10s} {number(r['angle_error_deg'], '7.2f')}° "
                     f"{number(r['contact_error_m'], '5.2f', 1e3)} mm "
                     f"{number(r['recon_rms_rel'], '7.2f', 100)} % "
                     f"{number(r['replans'], '4d')} {number(r['cell_s'], '5.0f')}")
        if r["error"]:
            lines.append(f"{'':12s} {r['status']}: {r['error'][:200]}")
    lines.append("")
    for loop, e in summary["by_loop"].items():
        a, c = e["angle_error_deg"], e["contact_error_m"]
        lines.append(f"{loop:8s}: {e['reached']} of {e['cells']} reached the goal"
                     + (f", {e['failed']} failed" if e["failed"] else "")
                     + (f"; angle median {a['median']:.2f}°, worst {a['worst']:.2f}°; contact "
                        f"median {1e3 * c['median']:.2f} mm, worst {1e3 * c['worst']:.2f} mm"
                        if a else ""))
    if summary.get("out"):
        lines.append(f"table: {summary['out']}")
    if summary.get("plot"):
        lines.append(f"wrote {summary['plot']}")
    return "\n".join(lines)


def _cell(value) -> str:
    return "-" if value is None else f"{value:g}" if isinstance(value, float) else str(value)
