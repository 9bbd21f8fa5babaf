"""Every script that reads a user file fails with ONE line on stderr and status 2 (never a traceback)
on a missing, empty, truncated, wrong-format or wrong-version file."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DESIGN = json.loads((ROOT / "config/controllers/K11.json").read_text())


def _cut_after(marker: bytes) -> bytes:
    """default.yaml truncated right after ``marker`` (a writer killed mid-file)."""
    text = (ROOT / "config/scenarios/default.yaml").read_bytes()
    return text[:text.index(marker) + len(marker)]


def _files(tmp: Path) -> dict:
    v2 = dict(DESIGN, version=2)
    blobs = {
        "empty.yaml": b"", "truncated.yaml": _cut_after(b"  model: dou"),
        "binary.yaml": b"\xff\xfe\x00junk", "list.yaml": b"- 1\n- 2\n",
        "empty.mcap": b"", "text.mcap": b"problem: attitude_global\n", "v1.mcap": b"\x89MCAP1\r\n" + bytes(32),
        "K11.json": json.dumps(v2).encode(), "rig_bad.yaml": b"plant_node:\n  ros__parameters:\n    mode: turbo\n",
    }
    for name, blob in blobs.items():
        (tmp / name).write_bytes(blob)
    return blobs


#: the verb each script is the shim of: its errors carry the verb's name
PROGS = {"simulate.py": "obm simulate", "run_rig.py": "obm rig", "analyze_bag.py": "obm bag analyze",
         "robustness_report.py": "obm robustness"}

CASES = [
    ("simulate.py", ["{t}/missing.yaml"], "error: scenario '{t}/missing.yaml' not found; give a YAML path or one of: "),
    ("simulate.py", ["{t}/empty.yaml"], "error: scenario file {t}/empty.yaml is empty"),
    ("simulate.py", ["{t}/truncated.yaml"], "error: scenario key 'oscillation.model' = 'dou' is unknown; "
     "allowed: none, single, double, bretschneider, ship_roll"),
    ("simulate.py", ["{t}/binary.yaml"], "error: scenario file {t}/binary.yaml is not UTF-8 text (byte 0)"),
    ("simulate.py", ["{t}/list.yaml"], "error: scenario must be a mapping, got list; allowed: a mapping with keys: "),
    ("run_rig.py", ["{t}/empty.yaml"], "error: scenario file {t}/empty.yaml is empty"),
    ("run_rig.py", ["--params", "{t}/rig_bad.yaml"], "error: parameter file {t}/rig_bad.yaml key "
     "'plant_node.ros__parameters.mode' = 'turbo' is unknown; allowed: lockstep, realtime"),
    ("run_rig.py", ["--params", "{t}/empty.yaml"], "error: parameter file {t}/empty.yaml is empty"),
    ("analyze_bag.py", ["{t}/missing.mcap"], "error: bag {t}/missing.mcap does not exist"),
    ("analyze_bag.py", ["{t}/empty.mcap"], "error: bag {t}/empty.mcap is empty"),
    ("analyze_bag.py", ["{t}/text.mcap"], "error: {t}/text.mcap is not an MCAP file (it starts with \"problem: attitud\"..., "
     "not the MCAP magic)"),
    ("analyze_bag.py", ["{t}/v1.mcap"], "error: bag {t}/v1.mcap: MCAP format version '1' is not supported"),
    ("analyze_bag.py", ["{t}"], "error: bag {t} is a directory; give the .mcap file"),
    ("robustness_report.py", ["--designs", "{t}", "--only", "K11"],
     "error: design file {t}/K11.json key 'version' = 2 is unknown; allowed: 1"),
    ("robustness_report.py", ["--designs", "{t}/none", "--only", "K11"],
     "error: {t}/none/K11.json: design file not found"),
]


@pytest.mark.parametrize("script,args,start", CASES, ids=[f"{c[0]}:{' '.join(c[1])}" for c in CASES])
def test_one_line_error(tmp_path, script, args, start):
    _files(tmp_path)
    t = str(tmp_path)
    p = subprocess.run([sys.executable, str(ROOT / "scripts" / script), *[a.format(t=t) for a in args]],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr
    assert p.stderr.startswith(f"{PROGS[script]}: " + start.format(t=t)), p.stderr
