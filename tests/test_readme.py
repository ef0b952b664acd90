"""The README's examples run as written: its complete station scenario simulates and holds its
object, and its table of named scenarios is the one ``dxgrip scenarios`` prints."""

import json
import re
from pathlib import Path

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def test_the_readmes_station_scenario_simulates_and_holds_its_object(tmp_path, dxgrip):
    section = README.split("`my_station.yaml`, a complete station scenario", 1)[1]
    yaml_text = re.search(r"```yaml\n(.*?)```", section, re.S).group(1)
    path = tmp_path / "my_station.yaml"
    path.write_text(yaml_text)
    rc, out, err = dxgrip("simulate", path, "--scenario-text", "grasp: {grasp_force: 8.0}",
                          "--duration", "0.55", "--json", "--quiet")  # before its task
    assert rc == 0, err
    summary = json.loads(out)
    assert summary["grasp_established_at_s"] is not None
    assert summary["grasp_lost_at_s"] is None
    start = summary["poses"]["object"]["initial"]
    end = summary["poses"]["object"]["final"]
    moved = sum((end[i][3] - start[i][3]) ** 2 for i in range(3)) ** 0.5
    assert moved < 0.01, moved  # held: within 10 mm of where it started (the drop)


def test_the_readmes_scenario_table_lists_every_named_scenario(dxgrip):
    rc, out, err = dxgrip("scenarios", "--json")
    assert rc == 0, err
    named = {s["name"]: s["commands"][0] for s in json.loads(out)}
    table = dict(re.findall(r"^\| `(\w+)` \| (plan|simulate|explore|execute|sweep) \|",
                            README, re.M))
    assert table == named


def test_the_readmes_sweep_file_loads_into_its_cells(tmp_path):
    from drake_dxgrip.sweep import load_sweep

    section = README.split("### Sweeps:", 1)[1]
    path = tmp_path / "sweep.yaml"
    path.write_text(re.search(r"```yaml\n(.*?)```", section, re.S).group(1))
    spec, cells = load_sweep(path)
    assert len(cells) == 2 * 3 * 5 * 2  # grid x random draws x seeds
    assert {c.closed_loop for c in cells} == {"off", "mocap"} and spec.description
