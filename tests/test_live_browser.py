"""The dashboard in a real browser (headless Chromium, the Debian package, driven by Playwright) on
``obm rig --mode realtime --live``: the page connects, a plotted error value is the bag's for the same sample, a
controller swap clicked on the page is recorded by the rig, swaps the CLI refuses are refused with
the CLI's own message, and a recording started and stopped on the page holds the rig's own samples. Skipped, with the reason, where Chromium or Playwright is missing."""
from __future__ import annotations

import math
import os
import re
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest
from livekit import HANG
from rosdomain import reserve


def _browser_or_skip():
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("no chromium on PATH (Debian package chromium; make setup installs it where it can)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (PyPI playwright, in requirements.txt)")
    return chromium, sync_playwright


def _cli_controller_set(capsys, *args) -> tuple[int, str]:
    """``obm controller set ARGS`` in this process (its own rclpy Context): status and the line it printed."""
    from obm_control.apps import controller_set
    capsys.readouterr()
    code = controller_set.main(list(args))
    out = capsys.readouterr()
    return code, (out.err or out.out).strip()


def test_dashboard_drives_the_rig(tmp_path, monkeypatch, capsys):
    chromium, sync_playwright = _browser_or_skip()
    from obm_control.baglog import read_run, run_metrics
    from obm_control.metrics import tracking_error
    from obm_msgs_py.bag import BagReader

    did = reserve("test_live_browser")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(did))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    bag = tmp_path / "rig.mcap"
    # a long realtime run, ended by SIGINT once the page has done its part (the bag is finalised)
    rig = subprocess.Popen([sys.executable, "-m", "obm_control.cli", "rig", "attitude_local_single", "--mode", "realtime",
                            "--duration", "300", "--live",
                            "--live-port", "0", "--bag", str(bag), "--domain-id", str(did)],
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=tmp_path)
    try:
        url = None
        for line in rig.stdout:
            if line.startswith("dashboard"):
                url = line.split()[1]
                break
        assert url, "obm rig --live printed no dashboard address"
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--headless=new"])
            try:
                page = browser.new_page(viewport={"width": 1400, "height": 1000})
                page.goto(url)
                page.wait_for_function("window.obmLive.connected && window.obmLive.errors.length > 50",
                                       timeout=HANG * 1000)
                assert page.locator("#conn").get_attribute("data-state") == "connected"
                # what the error plot's readout shows, read at one instant (it changes with every sample)
                shown = page.evaluate("""() => { const r = document.getElementById('err-readout');
                    return {"stamp-ns": r.dataset.stampNs, e1: r.dataset.e1, e2: r.dataset.e2, text: r.textContent}; }""")
                assert shown["text"].startswith("t ")
                # a swap clicked on the page
                page.select_option("#controller", "K22")
                page.click("#swap")
                page.wait_for_function("document.getElementById('swap-result').dataset.accepted !== ''",
                                       timeout=HANG * 1000)
                accepted = page.locator("#swap-result").inner_text()
                assert page.locator("#swap-result").get_attribute("data-accepted") == "true", accepted
                assert accepted == "accepted: controller.type=hinf, controller.design=K22"
                # what the CLI refuses, the page refuses with the CLI's message: an unknown law name (the CLI's
                # own check) and an unknown design (the node's validation, on the running rig)
                for name, design, cli_args in (("K99", "", ["K99"]), ("hinf", "no_such_design", ["hinf", "--design",
                                                                                                  "no_such_design"])):
                    page.fill("#controller-name", name)
                    page.fill("#controller-design", design)
                    page.click("#swap")
                    page.wait_for_function("document.getElementById('swap-result').dataset.accepted === 'false'",
                                           timeout=HANG * 1000)
                    code, line = _cli_controller_set(capsys, *cli_args, "--domain-id", str(did))
                    assert code != 0 and line
                    assert page.locator("#swap-result").inner_text() == line
                page.wait_for_function("window.obmLive.health.overruns !== undefined", timeout=HANG * 1000)
                # a recording started and stopped on the page, over at least 1 s of samples
                page.click("#record")
                page.wait_for_function("document.getElementById('record-result').textContent.startsWith('recording ')",
                                       timeout=HANG * 1000)
                assert page.locator("#record").inner_text() == "Stop recording"
                t_rec = int(page.locator("#err-readout").get_attribute("data-stamp-ns"))
                page.wait_for_function(f"Number(document.getElementById('err-readout').dataset.stampNs) > {t_rec + 10**9}",
                                       timeout=HANG * 1000)
                page.click("#record")
                page.wait_for_function("document.getElementById('record-result').textContent.startsWith('wrote ')",
                                       timeout=HANG * 1000)
                wrote = page.locator("#record-result").inner_text()
                assert page.locator("#record").inner_text() == "Start recording"
                page.screenshot(path=str(tmp_path / "dashboard.png"))
                # a second viewer started beside the running rig, without --scenario, takes the plant's
                other = subprocess.Popen([sys.executable, "-m", "obm_control.apps.live", "--port", "0", "--no-page",
                                          "--domain-id", str(did)], stdout=subprocess.PIPE, text=True)
                try:
                    first = other.stdout.readline()
                finally:
                    other.send_signal(signal.SIGINT)
                    other.communicate(timeout=HANG)
                assert "scenario attitude_local_single (attitude_local)" in first, first
            finally:
                browser.close()
        assert (tmp_path / "dashboard.png").stat().st_size > 10_000
        if os.environ.get("OBM_LIVE_SCREENSHOT"):        # docs/figures/live_dashboard.png is made this way
            shutil.copy(tmp_path / "dashboard.png", os.environ["OBM_LIVE_SCREENSHOT"])
    finally:
        rig.send_signal(signal.SIGINT)
        rig.communicate(timeout=HANG * 4)
    run = read_run(bag)
    m = run_metrics(run)
    assert m["controller_switches"] >= 1 and m["controller"] == "K22"        # the bag records the switch
    # the plotted value is the bag's for the same sample (its stamp), to the last bit of the JSON number
    t = run["log"]["t"]
    k = int(np.argmin(np.abs(t - int(shown["stamp-ns"]) * 1e-9)))
    assert abs(t[k] - int(shown["stamp-ns"]) * 1e-9) < 1e-9
    e = tracking_error(run["scenario"].problem, run["true_params"], run["log"])
    assert (float(shown["e1"]), float(shown["e2"])) == (e[k][0], e[k][1])
    assert f"e1 {math.degrees(e[k][0]):.3f}° e2 {math.degrees(e[k][1]):.3f}°" in shown["text"].replace("  ", " ")
    # the page's recording (runs/ under the rig's working directory): a stretch of the run, the rig's own
    # bag's bytes sample for sample
    m_wrote = re.fullmatch(r"wrote (\S+\.mcap) \((\d+) messages\)", wrote)
    assert m_wrote, wrote
    page_bag = tmp_path / m_wrote.group(1)
    assert page_bag.parent == tmp_path / "runs"

    def joint_states(path):
        with BagReader(path) as r:
            return {(m.message.header.stamp.sec, m.message.header.stamp.nanosec): m.data
                    for m in r.messages("/obm/joint_states")}, sum(r.message_counts.values())
    part, n_part = joint_states(page_bag)
    whole, _ = joint_states(bag)
    assert n_part == int(m_wrote.group(2))
    assert len(part) >= 100                                   # >= 1 s at 100 Hz
    assert all(whole[k] == v for k, v in part.items())
    # from its first sample to its last, every sample of the rig's bag (a realtime overrun skips a
    # sample index in both); the sample writers are TRANSIENT_LOCAL (docs/rig.md), so the recording
    # also holds up to 1000 samples from before the click
    stamps = sorted(sec * 10**9 + ns for sec, ns in part)
    assert sorted(k for k in (sec * 10**9 + ns for sec, ns in whole) if stamps[0] <= k <= stamps[-1]) == stamps
    # and through the readout at the stop: the stop drains the recorder to the newest sample the view has
    # (a recording begins with the writers' history, so on a loaded machine it ran over 1 s behind: seen)
    assert stamps[0] <= t_rec and stamps[-1] > t_rec + 10**9
    assert "behind the view" not in wrote


def test_dashboard_replays_a_bag(tmp_path):
    """``obm live BAG`` in the page: play, pause, scrub and rate drive the replay (no ROS graph)."""
    import threading

    from livekit import wait_until

    from obm_control.apps import live
    from obm_control.baglog import write_headless_bag
    from obm_control.runner import simulate
    from obm_plant.scenario import load_scenario
    chromium, sync_playwright = _browser_or_skip()
    sc = load_scenario("attitude_local_single", duration=4.0)
    bag = write_headless_bag(tmp_path / "h.mcap", sc, simulate(scenario=sc).log)
    stop, views = threading.Event(), []
    server = threading.Thread(target=live.run, kwargs=dict(bag=bag, port=0, http_port=0, paused=True, stop=stop,
                                                           on_ready=views.append), daemon=True)
    server.start()
    try:
        wait_until(lambda: views, "the replay server")
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--headless=new"])
            try:
                page = browser.new_page()
                page.goto(views[0].page_url)
                page.wait_for_function("window.obmLive.connected && window.obmLive.status.mode === 'replay'",
                                       timeout=HANG * 1000)
                assert page.locator("#replay-controls").is_visible() and not page.locator("#live-controls").is_visible()
                page.select_option("#rate", "10")
                page.click("#play")
                page.wait_for_function("window.obmLive.errors.length >= 200", timeout=HANG * 1000)
                page.click("#pause")
                page.wait_for_function("window.obmLive.status.playing === false", timeout=HANG * 1000)
                assert page.evaluate("window.obmLive.status.rate") == 10
                # scrub to 0.5 s: the plots restart there
                page.evaluate("""() => { const s = document.getElementById('scrub'); s.value = '0.5';
                                 s.dispatchEvent(new Event('change')); }""")
                page.wait_for_function("window.obmLive.status.did_seek === true || "
                                       "Math.abs(window.obmLive.status.time - window.obmLive.status.start - 0.5) < 1e-6",
                                       timeout=HANG * 1000)
                page.click("#play")
                page.wait_for_function("window.obmLive.errors.length > 0 && window.obmLive.errors[0].t < 1.0",
                                       timeout=HANG * 1000)
                assert page.evaluate("window.obmLive.errors[0].t") == pytest.approx(0.5)
            finally:
                browser.close()
    finally:
        stop.set()
        server.join(HANG)
