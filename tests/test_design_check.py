"""``obm design check`` (obm_control.apps.check_designs): the committed D–K designs against a re-run.

The slow test re-runs one design and compares μ (never bits); the fast ones feed the checker a re-run
that is better / worse than the committed file and check the verdict and the exit status."""
from types import SimpleNamespace

import pytest

from obm_control.apps import check_designs as cd
from obm_control.design import dk


def _fake_rerun(monkeypatch, factor):
    """dk_iteration/reduce_design replaced by results whose μ is ``factor`` × the committed file's."""
    import json
    from obm_plant.paths import config_dir

    def claim(n):
        return float(json.loads((config_dir() / "controllers" / f"{n}.json").read_text())["mu_upper"])

    def fake_dk(name, **kw):
        fake_dk.kw = kw
        return SimpleNamespace(name=name, mu_upper=factor * claim(name), order=30, wall_s=1.0, config="1b",
                               model="single")

    def fake_red(d, order=None):
        return SimpleNamespace(name=d.name + "red", mu_upper=factor * claim(d.name + "red"), order=order, wall_s=0.5)
    monkeypatch.setattr(dk, "dk_iteration", fake_dk)
    monkeypatch.setattr(dk, "reduce_design", fake_red)
    return fake_dk


def test_stale_design_is_named_with_both_numbers(monkeypatch, capsys):
    fake = _fake_rerun(monkeypatch, 0.9)                   # the re-run is 10 % better: the files are stale
    assert cd.main(["--only", "K1b1"]) == 1
    out = capsys.readouterr().out
    assert "K1b1: " in out and "K1b1red: " in out and "STALE" in out and "worse than the re-run's" in out
    # the re-run used the file's own settings
    assert fake.kw["rtol"] == pytest.approx(5e-3) and fake.kw["max_iter"] == 20


def test_current_design_passes_within_tolerance(monkeypatch, capsys):
    _fake_rerun(monkeypatch, 1 / 1.005)                    # the file is 0.5 % worse: within the 1 %
    res = cd.run(only="K1b1")
    assert res["stale"] == []
    for r in res["rows"]:
        # the file's claim is its controller's μ (recomputed from the controller, not read back)
        assert r["mu_file_recomputed"] == pytest.approx(r["mu_file"], rel=1e-2)


def test_bad_tolerance():
    from obm_msgs_py.errors import UsageError
    with pytest.raises(UsageError, match="--tol 2"):
        cd.run(only="K1b1", tol=2.0)


#: the D–K iteration is a local method whose path depends on the BLAS kernel's rounding: re-run with
#: OPENBLAS_CORETYPE=Zen (fresh clone, this machine) K1b2 ends at μ 0.4058 against the committed 0.4475
#: (10.3 % better; the default kernel reproduces the file within 1 %). A re-synthesis is not a
#: well-conditioned quantity across CPUs, so the test allows that spread; `obm design check` (1 %) is
#: the tool for the machine that made the files
CROSS_KERNEL_TOL = 0.15


def test_committed_design_is_current():
    """Re-run K1b2 with its file's settings: the committed μ (full and reduced) is not worse than the
    re-run by more than the cross-kernel spread of the D–K iteration (CROSS_KERNEL_TOL)."""
    res = cd.run(only="K1b2", tol=CROSS_KERNEL_TOL)
    assert res["stale"] == [], cd.format_text(res)
    assert {r["name"] for r in res["rows"]} == {"K1b2", "K1b2red"}
