"""Re-export of the one scenario loader, :func:`obm_plant.scenario.load_scenario` (the import path
docs/CORE_API.md documented)."""
from obm_plant.scenario import Scenario, ScenarioError, load_scenario  # noqa: F401
