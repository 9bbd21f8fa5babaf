"""Campaigns: spec validation, rows equal to simulate.py --json, crash-safe resume, Dask == pool."""
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from obm_control.campaign.cells import TIMING_COLUMNS
from obm_control.campaign.engine import run_campaign
from obm_control.campaign.spec import CampaignError, load_campaign, parse_campaign
from obm_control.campaign.store import Store

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = [sys.executable, str(ROOT / "scripts" / "campaign.py")]
PRESENT_NOW = {n: None for n in ("PID", "K11", "K12", "K13", "K21", "K22", "K23")}
DK = {f"K{i}b{j}red": 0.01 for i in (1, 2) for j in (1, 2, 3)}


def rows(table):
    """Rows without the wall-time columns, in table order."""
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in table.to_pylist()]


def write(tmp_path, data, name="c.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def test_robust_campaign_cells_and_constraints():
    camp = load_campaign("robust", present=PRESENT_NOW)
    assert len(camp.cells) == 3 * 11 * 3 * 3                     # 297: PID + K1j + K2j per oscillation
    osc_of = {"1": "single", "2": "double", "3": "bretschneider"}
    for c in camp.cells:
        ctrl = c.values["controller"]
        if ctrl != "PID":
            assert c.values["oscillation"] == osc_of[ctrl[-1]]
    assert sorted({c.values["payload_width_mm"] for c in camp.cells}) == list(range(11))
    later = load_campaign("robust", present={**PRESENT_NOW, **DK, "K22_100Hz_copy": 0.001})
    assert len(later.cells) == 495                              # once the D-K designs exist
    assert not any(c.values["controller"] == "K22_100Hz_copy" for c in later.cells)


def test_absent_controllers_are_skipped_with_a_message():
    camp = load_campaign("smc", present=PRESENT_NOW)
    assert {c.values["controller"] for c in camp.cells} == {"PID"}
    assert all(c.values["Ts"] == 0.001 for c in camp.cells)
    msgs = [m for m, n in camp.skipped]
    assert any("'SMC-I' is not available" in m and "99 cells" in m for m in msgs)
    with_smc = load_campaign("smc", present={**PRESENT_NOW, "SMC-I": None})
    assert len(with_smc.cells) == 2 * 99


@pytest.mark.parametrize("data,key", [
    ({"name": "x", "axes": {"payload_widht_mm": [1]}}, "payload_widht_mm"),
    ({"name": "x", "axes": {"payload_width_mm": {"start": 0, "stop": 1, "step": 0}}}, "axes.payload_width_mm"),
    ({"name": "x", "axis": {}}, "axis"),
    ({"axes": {"Ts": [0.01]}}, "name"),
    ({"name": "x", "rules": [{"when": {"controler": "K*"}, "only": {"oscillation": ["single"]}}]}, "controler"),
])
def test_bad_campaign_names_the_key(data, key):
    with pytest.raises(CampaignError) as exc:
        parse_campaign(data, present=PRESENT_NOW)
    assert key in str(exc.value) and "\n" not in str(exc.value)


def test_bad_campaign_file_cli_one_line(tmp_path):
    p = write(tmp_path, {"name": "x", "axes": {"payload_width_mm": {"start": 0, "stop": 2, "stepp": 1}}})
    r = subprocess.run(CAMPAIGN + [str(p), "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "axes.payload_width_mm" in lines[0] and "stepp" in lines[0], r.stderr
    bad_value = write(tmp_path, {"name": "x", "axes": {"payload_width_mm": [11]}}, "v.yaml")
    r = subprocess.run(CAMPAIGN + [str(bad_value), "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2 and "payload_width_mm" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_three_random_cells_equal_simulate_json(tmp_path):
    camp = load_campaign("robust")
    rng = random.Random(10)
    picks = rng.sample(camp.cells, 3)
    camp.cells = picks
    run_campaign(camp, tmp_path / "o", workers=1, progress=False)
    table = pq.read_table(tmp_path / "o" / "results.parquet").to_pylist()
    assert [r["cell_id"] for r in table] == [c.cell_id for c in sorted(picks, key=lambda c: c.index)]
    for row in table:
        v = {k: row[k] for k in ("problem", "oscillation", "payload_width_mm", "encoder_resolution_deg")}
        out = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), f"{v['problem']}_{v['oscillation']}",
                              "--controller", row["controller_axis"], "--payload-width", repr(v["payload_width_mm"]),
                              "--resolution", repr(v["encoder_resolution_deg"]), "--json"],
                             capture_output=True, text=True, check=True).stdout
        ref = json.loads(out)
        assert set(ref) <= set(row)
        for k, val in ref.items():
            if k not in TIMING_COLUMNS:
                assert row[k] == val, k
        assert row["error"] == "" and row["git_commit"] and len(row["scenario_sha256"]) == 64
        assert row["design_sha256"] == ("" if row["controller"] == "PID" else
                                        __import__("hashlib").sha256((ROOT / row["design_file"]).read_bytes()).hexdigest())


SLOW = {  # estimator base source (its streaming code runs per sample): slow enough to be killed half-way
    "name": "slow", "scenario": "attitude_global_double",
    "axes": {"controller": ["PID", "K22"], "payload_width_mm": {"start": 0, "stop": 9, "step": 1},
             "base_source": ["estimator"], "duration": [4.0]},
}


HANG = 300.0   # s: bounds a wait only; exceeded by a hung campaign, never by a slow machine


def part_ids(out):
    """cell_ids of the whole part files in ``out`` (a half-written part is a hidden .tmp file)."""
    parts = sorted((out / "parts").glob("part-*.parquet")) if (out / "parts").is_dir() else []
    return [c for f in parts for c in pq.read_table(f, columns=["cell_id"]).column("cell_id").to_pylist()]


def wait_for_parts(proc, out, n, timeout=HANG):
    """Poll until the running campaign has stored ``n`` part files; fails if it exits first."""
    deadline = time.monotonic() + timeout
    while not ((out / "parts").is_dir() and len(list((out / "parts").glob("part-*.parquet"))) >= n):
        assert proc.poll() is None, f"campaign exited ({proc.returncode}) before storing {n} parts"
        assert time.monotonic() < deadline, f"no {n} parts within {timeout} s: campaign hung"
        time.sleep(0.01)                          # polling the directory


def _state(pid):
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return "X"


def _group(pgid):
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[2]) == pgid:
                    pids.append(int(d.name))
            except (FileNotFoundError, ProcessLookupError, IndexError, ValueError):
                pass
    return pids


def stop_group(pid, group=True, timeout=HANG):
    """SIGSTOP ``pid`` (its whole process group if ``group``) and wait until the kernel has stopped
    every process of it: from then on nothing more is written."""
    if group:
        os.killpg(pid, signal.SIGSTOP)
    else:
        os.kill(pid, signal.SIGSTOP)
    deadline = time.monotonic() + timeout
    while not all(_state(q) in "TtZX" for q in (_group(pid) if group else [pid])):
        assert time.monotonic() < deadline, "SIGSTOP not taken"
        time.sleep(0.005)


def test_sigkill_then_resume_equals_uninterrupted_run(tmp_path):
    p = write(tmp_path, SLOW)
    out = tmp_path / "killed"
    proc = subprocess.Popen(CAMPAIGN + [str(p), "--out", str(out), "--workers", "1", "--chunk", "1", "--no-progress"],
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        wait_for_parts(proc, out, 2)
        stop_group(proc.pid)                      # frozen: the parts on disk are all it will ever write
        seen = part_ids(out)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    partial = Store(out).read()
    # every part stored before the kill is kept, whole; nothing else: a kill loses no finished row
    assert sorted(partial.column("cell_id").to_pylist()) == sorted(seen)
    assert 2 <= partial.num_rows < 20 and not (out / "results.parquet").exists()
    r = subprocess.run(CAMPAIGN + [str(p), "--out", str(out), "--resume", "--json", "--no-progress"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["n_resumed"] == partial.num_rows and summary["n_runs"] == 20 - partial.num_rows
    resumed = pq.read_table(out / "results.parquet")
    ref_out = tmp_path / "whole"
    run_campaign(load_campaign(p), ref_out, workers=1, progress=False)
    whole = pq.read_table(ref_out / "results.parquet")
    ids = resumed.column("cell_id").to_pylist()
    assert len(ids) == len(set(ids)) == 20
    assert rows(resumed) == rows(whole)
    assert not list((out / "parts").glob("part-*.parquet"))
    # a second resume has nothing to do
    r = subprocess.run(CAMPAIGN + [str(p), "--out", str(out), "--resume", "--json", "--no-progress"],
                       capture_output=True, text=True)
    assert json.loads(r.stdout)["n_runs"] == 0 and rows(pq.read_table(out / "results.parquet")) == rows(whole)


def test_existing_results_need_resume(tmp_path):
    p = write(tmp_path, {"name": "tiny", "axes": {"payload_width_mm": [1, 2], "duration": [1.0]}})
    run_campaign(load_campaign(p), tmp_path / "o", workers=1, progress=False)
    with pytest.raises(CampaignError, match="--resume"):
        run_campaign(load_campaign(p), tmp_path / "o", workers=1, progress=False)


def test_dask_local_equals_process_pool(tmp_path):
    pytest.importorskip("distributed")
    data = {"name": "small", "scenario": "{problem}_double",
            "axes": {"problem": ["attitude_local", "position_global"], "controller": ["PID", "K22"],
                     "payload_width_mm": [0, 4, 10], "duration": [6.0]},
            "cells": [{"problem": "attitude_global", "controller": "PID", "payload_width_mm": 5,
                       "duration": 3.0, "base_source": "estimator"}]}
    p = write(tmp_path, data)
    s_pool = run_campaign(load_campaign(p), tmp_path / "pool", workers=2, chunk=2, progress=False)
    s_dask = run_campaign(load_campaign(p), tmp_path / "dask", workers=2, dask="local", chunk=2, progress=False)
    assert s_pool["engine"] == "pool" and s_dask["engine"] == "dask-local" and s_dask["n_runs"] == 13
    a, b = pq.read_table(tmp_path / "pool" / "results.parquet"), pq.read_table(tmp_path / "dask" / "results.parquet")
    assert a.schema == b.schema
    assert rows(a) == rows(b)
    assert {r["driver"] for r in a.to_pylist()} == {"batch"}        # every law and base source is compiled


def test_sigterm_keeps_finished_rows(tmp_path):
    """SIGTERM to the campaign process (not its group): it stops, says so, keeps whole part files only."""
    p = write(tmp_path, SLOW)
    out = tmp_path / "term"
    proc = subprocess.Popen(CAMPAIGN + [str(p), "--out", str(out), "--workers", "2", "--chunk", "1", "--no-progress"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        wait_for_parts(proc, out, 2)
        stop_group(proc.pid, group=False)         # the parent (it alone writes parts) frozen, then signalled
        seen = part_ids(out)
        proc.send_signal(signal.SIGTERM)          # pending until SIGCONT: handled at once on resuming
        os.kill(proc.pid, signal.SIGCONT)
        _, err = proc.communicate(timeout=HANG)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130 and "--resume" in err
    stored = Store(out).read()
    ids = stored.column("cell_id").to_pylist()
    # the rows stored before the signal are kept; it stops at once (at most the part being written
    # when the signal came is added), and a part file is whole or absent
    assert set(seen) <= set(ids) and len(ids) <= len(seen) + 1 and len(ids) < 20
    assert sorted(ids) == sorted(part_ids(out))
    r = subprocess.run(CAMPAIGN + [str(p), "--out", str(out), "--resume", "--json", "--no-progress"],
                       capture_output=True, text=True)
    assert r.returncode == 0 and json.loads(r.stdout)["n_runs"] == 20 - stored.num_rows
    ids = pq.read_table(out / "results.parquet").column("cell_id").to_pylist()
    assert len(ids) == len(set(ids)) == 20


def test_resume_reruns_cells_whose_run_stopped(tmp_path):
    from obm_control.campaign.cells import make_task, run_task
    from obm_control.campaign.store import axis_types
    camp = parse_campaign({"name": "e", "axes": {"payload_width_mm": [1, 2, 3], "duration": [2.0]}})
    store = Store(tmp_path)
    rows_ = [run_task(make_task(camp.scenario, c)) for c in camp.cells]
    broken = dict(rows_[1], rmse=None, error="run stopped: (simulated)")
    store.write_part([rows_[0], broken], axis_types(camp.cells))
    assert store.done_ids() == {camp.cells[0].cell_id}
    s = run_campaign(camp, tmp_path, workers=1, resume=True, progress=False)
    assert s["n_runs"] == 2 and s["n_resumed"] == 1 and s["n_errors"] == 0
    table = pq.read_table(tmp_path / "results.parquet").to_pylist()
    assert [r["cell_id"] for r in table] == [c.cell_id for c in camp.cells]
    assert [r["rmse"] for r in table] == [r["rmse"] for r in rows_] and all(r["error"] == "" for r in table)


def test_registered_hinf_name_without_design_file_is_absent(tmp_path):
    from obm_control.campaign.spec import available_controllers
    (tmp_path / "K22.json").write_text('{"Ts": 0.01}')
    present = available_controllers(tmp_path)
    assert "K22" in present and "K11" not in present and "PID" in present


def test_rig_profile_flag_runs_every_cell_on_that_rig(tmp_path, monkeypatch):
    """``obm campaign --rig-profile lab``: every cell is the lab rig's run (row = simulate with
    rig_profile lab, not the ideal one), rows go to <name>-lab/, a campaign that already varies the
    profile refuses the flag."""
    from obm_control.apps import campaign as app
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    cfg = tmp_path / "two.yaml"
    cfg.write_text(yaml.safe_dump({"name": "two", "scenario": "attitude_global_double",
                                   "axes": {"controller": ["PID"], "payload_width_mm": [2, 7], "duration": [6.0]}}))
    monkeypatch.chdir(tmp_path)
    s = app.run(config=str(cfg), workers=1, progress=False, rig_profile="lab")
    assert Path(s["out"]) == Path("results") / "campaigns" / "two-lab"
    rows = pq.read_table(Path(s["out"]) / "results.parquet").to_pylist()
    assert [r["payload_width_mm"] for r in rows] == [2, 7] and all(r["error"] == "" for r in rows)
    for r in rows:
        kw = dict(payload_width_mm=r["payload_width_mm"], duration=6.0)
        lab = simulate(scenario=load_scenario("attitude_global_double", rig_profile="lab", **kw)).metrics["rmse"]
        ideal = simulate(scenario=load_scenario("attitude_global_double", **kw)).metrics["rmse"]
        assert r["rmse"] == pytest.approx(lab, rel=1e-12) and abs(lab - ideal) > 1e-3 * ideal
    with pytest.raises(CampaignError, match="already varies rig_profile"):
        app.run(config="lab_robust", workers=1, progress=False, rig_profile="ideal")


def test_the_rig_hash_follows_the_file_and_config_dir_the_environment(tmp_path, monkeypatch):
    """rig_sha256 is cached on (path, mtime, size) and config_dir's search per working directory: a changed
    rig.yaml is hashed again, and OBM_CONFIG_DIR still overrides a cached search."""
    import hashlib
    import os

    from obm_control.campaign.cells import rig_sha256
    from obm_plant.paths import config_dir
    found = config_dir()
    assert config_dir() == found and (found / "rig.yaml").is_file()
    cfg = tmp_path / "config"
    cfg.mkdir()
    (cfg / "rig.yaml").write_text("a: 1\n")
    monkeypatch.setenv("OBM_CONFIG_DIR", str(cfg))
    assert config_dir() == cfg
    assert rig_sha256() == hashlib.sha256(b"a: 1\n").hexdigest()
    (cfg / "rig.yaml").write_text("a: 22\n")
    os.utime(cfg / "rig.yaml", ns=(1, 10**18))          # a new modification time, whatever the clock's grain
    assert rig_sha256() == hashlib.sha256(b"a: 22\n").hexdigest()
    monkeypatch.delenv("OBM_CONFIG_DIR")
    assert config_dir() == found
