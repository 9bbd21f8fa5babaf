"""Every verb of the `obm` registry, as a user runs it (``python -m obm_control.cli``, no ROS graph):
``--help`` exits 0 and shows the row's examples, one of them a real invocation; a bad invocation is
exactly one line ``obm <verb>: error: <message>`` on stderr, nothing on stdout, exit status 2."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from obm_control.cli.registry import VERBS

#: one bad invocation per verb and the message it must give (default: an unknown flag); where the
#: verb checks a value itself, that check, named as the user typed it
BAD = {
    "simulate": (["--payload-width", "-3"], "--payload-width -3: must be between 0 and 10 mm"),
    "rig": (["--resolution", "-1"], "--resolution -1: must be between 0 and 90 deg"),
    "design": (["--only", "K99"], "--only K99: unknown controller(s); allowed: K11, "),
    "design check": (["--tol", "2"], "--tol 2: must be >= 0 and < 1"),
    "robustness": (["--only", "K99"], "--only K99: unknown controller(s); allowed: "),
    "estimate": (["--seeds", "0"], "--seeds 0: must be >= 1"),
    "estimate bounds": (["--case", "Z9"], "argument --case: invalid choice: 'Z9'"),
    "estimate oracle": (["--members", "-1"], "--members -1: must be >= 0"),
    "tune": (["F", "--F1", "90:20"], "--F1 90:20: need LO <= HI and STEP > 0"),
    "sensitivity": (["--controller", "K99"], "--controller K99: unknown; allowed: "),
    "calibrate": (["--n", "4"], "--n 4: must be >= 8"),
    "identify": (["/no/such/bag.mcap"], "bag /no/such/bag.mcap does not exist"),
    "campaign": (["robust", "--workers", "0"], "--workers 0: must be >= 1"),
    "campaign plots": (["results"], "the following arguments are required: --out"),
    "report": (["--ensemble", "4"], "--ensemble 4: a report's intervals need N >= 16"),
    "smc study": (["--table", "6.4"], "--table '6.4' is unknown; allowed: 6.3"),
    "smc stability": (["--set", "nope"], "allowed: nominal, robust, example"),
    "faults": (["--domain-id", "999"], "--domain-id 999: must be between 0 and 232"),
    "bench": (["--jobs", "0"], "--jobs 0: must be >= 1"),
    "bench mu": (["--designs", "K9"], "--designs K9: unknown controller(s); allowed: K1b1, "),
    "bench campaign": (["--repeat", "0"], "--repeat 0: must be >= 1"),
    "bench ros": (["--realtime-duration", "0"], "--realtime-duration 0: must be > 0 s"),
    "controller set": (["K22", "--timeout", "0"], "--timeout 0: must be > 0 s"),
    "live": (["--port", "70000"], "--port 70000: must be 0..65535"),
    "bag analyze": (["/no/such/bag.mcap"], "bag /no/such/bag.mcap does not exist"),
    "bag play": (["/no/such/bag.mcap", "--rate", "-2"], "argument -r/--rate: --rate '-2': a positive speed factor or 'max'"),
    "host jitter": (["--duration", "0"], "--duration 0 / --period 0.01: must be positive"),
    "rt attribution": (["--runs", "0"], "--runs 0: must be >= 1"),
    "under-load": ([], "no command given (obm under-load -- COMMAND ...)"),
    "intruder": (["--mode", "polite"], "argument --mode: invalid choice: 'polite'"),
    "topic echo": ([], "the following arguments are required: topic"),
    "topic hz": ([], "the following arguments are required: topic"),
    "param list": ([], "the following arguments are required: node"),
    "param get": (["controller_node"], "the following arguments are required: name"),
    "param set": (["controller_node", "base_source"], "the following arguments are required: value"),
    "bag info": (["/no/such/bag.mcap"], "does not exist"),
    "bag export": (["/no/such/bag.mcap", "--to", "xlsx", "out"], "invalid choice: 'xlsx'"),
    "bag recover": (["/no/such/bag.mcap"], "bag /no/such/bag.mcap does not exist"),
    "bag reindex": (["/no/such/bag.mcap"], "bag /no/such/bag.mcap does not exist"),
    "topic info": ([], "the following arguments are required: topic"),
    "node info": ([], "the following arguments are required: node"),
    "param dump": ([], "the following arguments are required: node"),
}
UNKNOWN_FLAG = (["--no-such-flag"], "unrecognized arguments: --no-such-flag")


#: one fresh interpreter imports what every verb imports, then forks a child per invocation: the child
#: runs ``python -m obm_control.cli ARGS`` (runpy, as ``-m`` does) with its fd 1 and 2 on files, so each
#: invocation is a process of its own as a user's is, without 90 interpreter start-ups (~1 s CPU each)
FORK_RUNNER = r"""
import json, os, runpy, sys, tempfile
import numpy, numba, obm_estimation, obm_control.laws, obm_control.cli.main  # noqa: F401 (loaded once)
jobs, out = json.loads(sys.stdin.read()), {}
for key, args in jobs:
    fo, fe = tempfile.TemporaryFile(), tempfile.TemporaryFile()
    pid = os.fork()
    if pid == 0:
        os.dup2(fo.fileno(), 1)
        os.dup2(fe.fileno(), 2)
        sys.argv = ["obm", *args]
        code = 0
        try:
            runpy.run_module("obm_control.cli", run_name="__main__", alter_sys=True)
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        except BaseException:
            import traceback
            traceback.print_exc()
            code = 1
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    _, status = os.waitpid(pid, 0)
    texts = []
    for f in (fo, fe):
        f.seek(0)
        texts.append(f.read().decode())
    out[key] = [os.waitstatus_to_exitcode(status), *texts]
sys.stdout.write(json.dumps(out))
"""


def obm_all(jobs: dict) -> dict:
    """{key: CompletedProcess} of ``obm ARGS`` for every {key: ARGS} (FORK_RUNNER)."""
    import json
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    keys = {f"{i}": k for i, k in enumerate(jobs)}
    p = subprocess.run([sys.executable, "-c", FORK_RUNNER], input=json.dumps([[i, jobs[k]] for i, k in keys.items()]),
                       capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return {keys[i]: subprocess.CompletedProcess(jobs[keys[i]], rc, so, se)
            for i, (rc, so, se) in json.loads(p.stdout).items()}


@pytest.fixture(scope="module")
def runs():
    """{(verb, "help" | "bad"): CompletedProcess}."""
    jobs = {(v.name, "help"): [*v.words, "--help"] for v in VERBS}
    jobs.update({(v.name, "bad"): [*v.words, *BAD.get(v.name, UNKNOWN_FLAG)[0]] for v in VERBS})
    return obm_all(jobs)


def test_a_forked_invocation_is_the_command():
    """The fork runner gives what a fresh ``python -m obm_control.cli`` gives (status, both streams)."""
    args = [["simulate", "--payload-width", "-3"], ["campaign", "--help"]]
    forked = obm_all({i: a for i, a in enumerate(args)})
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    for i, a in enumerate(args):
        p = subprocess.run([sys.executable, "-m", "obm_control.cli", *a], capture_output=True, text=True, env=env,
                           timeout=300)
        assert (forked[i].returncode, forked[i].stdout, forked[i].stderr) == (p.returncode, p.stdout, p.stderr)


def test_every_bad_invocation_is_listed_for_a_verb():
    assert set(BAD) <= {v.name for v in VERBS}


@pytest.mark.parametrize("verb", VERBS, ids=[v.name for v in VERBS])
def test_help_shows_a_real_example(runs, verb):
    p = runs[(verb.name, "help")]
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("usage: ") and f"obm {verb.name}" in p.stdout.splitlines()[0] + p.stdout
    block = p.stdout[p.stdout.index("examples:\n"):].splitlines()[1:]
    examples = [x.strip() for x in block if x.startswith("  obm ")]
    assert examples and examples == list(verb.examples), examples
    assert any(e.startswith(f"obm {verb.name}") and "--help" not in e.split() for e in examples), examples


@pytest.mark.parametrize("verb", VERBS, ids=[v.name for v in VERBS])
def test_bad_invocation_is_one_line_with_status_2(runs, verb):
    p = runs[(verb.name, "bad")]
    _, needle = BAD.get(verb.name, UNKNOWN_FLAG)
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert p.stdout == "", p.stdout
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and p.stderr.endswith("\n"), p.stderr
    assert lines[0].startswith(f"obm {verb.name}: error: ") and needle in lines[0], lines[0]


def test_every_option_has_help_text():
    """Each option of each module verb's parser says what it does."""
    import argparse
    import importlib
    for v in VERBS:
        if not v.module:
            continue
        mod = importlib.import_module(v.module)
        make = getattr(mod, "parser", None)
        if make is None:                      # a verb that passes its arguments on (bag play)
            continue
        for action in make()._actions:
            if isinstance(action, argparse._HelpAction) or action.help == argparse.SUPPRESS:
                continue
            assert action.help, (v.name, action.option_strings or action.dest)
