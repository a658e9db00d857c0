"""Paper scenarios as TOML data: the registry, strict loading, running."""

from neuroarm.scenarios.loader import (LoadedScenario, apply_override, load_scenario, parse_value, scenario_ids,
                                       scenario_path)
from neuroarm.scenarios.runner import check_expected, run_scenario, write_outputs

__all__ = ["load_scenario", "LoadedScenario", "scenario_ids", "scenario_path", "apply_override", "parse_value",
           "run_scenario", "check_expected", "write_outputs"]
