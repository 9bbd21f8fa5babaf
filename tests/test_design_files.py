"""Design files: round trip, validation errors, and reproducibility of the committed files."""
import json
import numpy as np
import pytest

from obm_control.design.designfile import DesignFileError, load_design, write_design
from obm_control.design.synthesis import CONTROLLER_NAMES, design_checks, design_siso
from obm_plant.paths import config_dir

COMMITTED = config_dir() / "controllers"


@pytest.fixture(scope="module")
def k21():
    return design_siso("K21")


@pytest.fixture()
def good_file(tmp_path, k21):
    return write_design(k21, tmp_path / "K21.json", checks=design_checks(k21))


def test_round_trip(good_file, k21):
    d = load_design(good_file, expected_Ts=0.01)
    assert d.name == "K21" and d.order == 7 and d.Ts == 0.01 and d.discretisation == "foh"
    np.testing.assert_array_equal(d.Ad, np.asarray(k21.Kd.A))
    np.testing.assert_array_equal(d.Cc, np.asarray(k21.K.C))
    assert d.gamma == k21.gamma and d.F == (66.0, 24.0)
    data = d.data
    for key in ("gamma_opt", "gamma_bound", "poles", "zeros", "weights", "parameters", "checks", "continuous"):
        assert key in data
    assert len(data["poles"]) == 7 and all(len(p) == 2 for p in data["poles"])


def test_committed_files_are_complete_and_reproducible(tmp_path):
    for name in CONTROLLER_NAMES:
        d = load_design(COMMITTED / f"{name}.json", expected_Ts=0.01)
        assert d.name == name
    # regenerate one design with the script's function and compare every number
    import design_controllers as mod          # scripts/ is on sys.path (conftest)
    summary = mod.generate(["K22"], tmp_path)
    assert summary[0]["name"] == "K22"
    new = json.loads((tmp_path / "K22.json").read_text())
    old = json.loads((COMMITTED / "K22.json").read_text())
    new.pop("software"), old.pop("software")

    def compare(a, b, path=""):
        if isinstance(a, dict):
            assert set(a) == set(b), path
            for k in a:
                compare(a[k], b[k], f"{path}.{k}")
        elif isinstance(a, list):
            assert len(a) == len(b), path
            for i, (x, y) in enumerate(zip(a, b)):
                compare(x, y, f"{path}[{i}]")
        elif isinstance(a, float):
            assert a == pytest.approx(b, rel=1e-7, abs=1e-9), path
        else:
            assert a == b, path
    compare(new, old)


def corrupt(path, mutate):
    data = json.loads(path.read_text())
    mutate(data)
    path.write_text(json.dumps(data))
    return path


def test_missing_and_unreadable(tmp_path, good_file):
    with pytest.raises(DesignFileError, match="not found"):
        load_design(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "obm-hinf-design", "vers')
    with pytest.raises(DesignFileError, match="not a readable JSON"):
        load_design(bad)
    bad.write_text("[1, 2]")
    with pytest.raises(DesignFileError, match="format"):
        load_design(bad)


@pytest.mark.parametrize("mutate,msg", [
    (lambda d: d.pop("discrete"), "key 'discrete' is missing; allowed: a mapping with keys: A, B, C, D, dt$"),
    (lambda d: d["discrete"].pop("B"), "discrete.B"),
    (lambda d: d["discrete"].__setitem__("C", [[1.0, 2.0]]), r"shape \(1, 2\), expected \(1, 7\)"),
    (lambda d: d["continuous"].__setitem__("A", [[0.0]]), r"continuous.A' has shape"),
    (lambda d: d["discrete"]["A"][0].__setitem__(0, "x"), r"key 'discrete.A\[0\]\[0\]' = 'x' is not allowed \(input should be a valid number\); allowed: a number$"),
    (lambda d: d["discrete"]["D"][0].__setitem__(0, float("nan")), r"key 'discrete.D\[0\]\[0\]' = nan is not allowed \(input should be a finite number\)"),
    (lambda d: d.__setitem__("Ts", 0.001), "must be > 0 and equal discrete.dt"),
    (lambda d: d.__setitem__("version", 99), "key 'version' = 99 is unknown; allowed: 1$"),
        (lambda d: d.__setitem__("colour", 1), "key 'colour' is unknown; allowed: format, version, name, "),
        (lambda d: d["discrete"].__setitem__("E", [[1.0]]), "key 'discrete.E' is unknown; allowed: A, B, C, D, dt$"),
    (lambda d: d.__setitem__("F", [66.0]), r"key 'F' = \[66.0\] is not allowed .*allowed: a list of 2 × \(a number\)"),
    (lambda d: d["discrete"].__setitem__("A", (2.0 * np.eye(7)).tolist()), "unstable"),
])
def test_validation_errors(good_file, mutate, msg):
    with pytest.raises(DesignFileError, match=msg):
        load_design(corrupt(good_file, mutate))


def test_wrong_sampling_period(good_file):
    with pytest.raises(DesignFileError, match="designed for Ts = 0.01"):
        load_design(good_file, expected_Ts=0.001)


def test_design_script_json_output(tmp_path, capsys):
    import design_controllers as mod
    assert mod.main(["--only", "K11,K21", "--out", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [o["name"] for o in out] == ["K11", "K21"]
    for o in out:
        assert set(o) == {"name", "gamma", "order", "poles", "zeros"}
        assert len(o["poles"]) == o["order"] and all(len(z) == 2 for z in o["poles"] + o["zeros"])
        assert load_design(tmp_path / f"{o['name']}.json").gamma == o["gamma"]
    with pytest.raises(SystemExit, match="unknown controller"):
        mod.main(["--only", "K99", "--out", str(tmp_path)])


def test_F_search_single_point_matches_committed_K22():
    """The F-search machinery at F = [66, 24] reproduces the committed K22 on its scenario."""
    import design_controllers as mod
    from obm_control.runner import simulate
    from obm_control.scenario import load_scenario
    res = mod.search_F([66.0], [24.0])
    rmse = simulate(scenario=load_scenario("attitude_global_double", controller="K22")).metrics["rmse"]
    assert res["F_best"] == [66.0, 24.0]
    assert res["cost_best"] == pytest.approx(rmse * np.sqrt(802), rel=1e-9)
    assert mod.parse_range("20:30:5") == [20.0, 25.0, 30.0]
