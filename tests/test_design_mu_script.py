"""obm design (obm_control.apps.design), μ-synthesis path: a failing design is reported by name, writes no
file, and the others continue."""
from obm_control.apps import design
from obm_control.design import dk
from obm_msgs_py.errors import UsageError


def _script():
    return design


def test_failing_designs_reported_and_no_file(tmp_path, monkeypatch, capsys):
    calls = []

    def fake(name, **kw):
        calls.append(name)
        raise dk.DesignError(f"{name}: H-infinity synthesis infeasible for gamma <= 10000")

    monkeypatch.setattr(dk, "dk_iteration", fake)
    summary, failed = _script().generate_mu(["K1b1", "K2b3"], tmp_path)
    assert calls == ["K1b1", "K2b3"]                       # the second design still ran
    assert summary == [] and len(failed) == 2
    assert failed[0].startswith("K1b1: ") and "infeasible" in failed[0]
    assert list(tmp_path.iterdir()) == []
    assert "design failed: K2b3" in capsys.readouterr().err


def test_unknown_mu_name_rejected():
    import pytest
    with pytest.raises(UsageError, match="K1b4"):
        _script().parse_names("K1b4")
