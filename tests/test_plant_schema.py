"""The scenario schema (obm_plant.schema) against its documentation, config/scenarios/default.yaml."""
from pathlib import Path

import yaml

from obm_msgs_py.validation import key_paths
from obm_plant.scenario import load_scenario
from obm_plant.schema import ScenarioFile

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "config/scenarios/default.yaml"


def _paths(d, prefix=""):
    out = set()
    for k, v in d.items():
        out.add(prefix + k)
        if isinstance(v, dict):
            out |= _paths(v, prefix + k + ".")
    return out


def test_default_yaml_documents_exactly_the_schema():
    """Every key the schema accepts is in default.yaml (active or as a '#~' optional line) and no
    documented key is unknown to the schema."""
    text = DEFAULT.read_text()
    full = "\n".join(line.replace("#~ ", "", 1).replace("#~", "", 1) if line.lstrip().startswith("#~") else line
                     for line in text.splitlines())
    documented = _paths(yaml.safe_load(full))
    schema = key_paths(ScenarioFile)
    assert documented - schema == set(), "documented but not in the schema"
    assert schema - documented == set(), "in the schema but not documented in default.yaml"


def test_every_committed_scenario_validates():
    for f in sorted((ROOT / "config/scenarios").glob("*.yaml")):
        sc = load_scenario(f)
        assert sc.name in (f.stem, "attitude_global_double") and sc.source == f.read_text()


def test_default_values_in_the_documentation_are_the_schema_defaults():
    """The '#~' optional lines show the default each key has when absent (estimator block)."""
    text = DEFAULT.read_text()
    lines = text.splitlines()
    i = next(i for i, line in enumerate(lines) if line.startswith("#~ estimator"))
    j = next(j for j in range(i + 1, len(lines)) if not lines[j].startswith("#~   "))
    est = yaml.safe_load("\n".join(line.split("#~ ", 1)[1] for line in lines[i:j]))["estimator"]
    assert est == {k: f.default for k, f in ScenarioFile.model_fields["estimator"].annotation.model_fields.items()}
    sc = load_scenario({"problem": "attitude_global"})
    assert (sc.duration, sc.Ts, sc.payload_width_mm, sc.substeps, sc.torque_limit_scale, sc.base_source) == \
        (20.0, 0.01, 5.0, 2, 1.0, "encoder")
