"""Scenario files: the schema, loading and overrides, the resolved scene, feasibility."""

from .feasibility import FeasibilityEstimate, InfeasibleScenarioError, check_feasible, validity_warnings
from .loading import (
           apply_overrides,
           build_scenario,
           load_scenario,
           parse_override,
           parse_scenario,
)
from .resolve import ResolvedNumerics, Scene, medium_of, resolve
from .schema import SCHEMA, Scenario, ScenarioError, key_table

__all__ = ["Scenario", "ScenarioError", "SCHEMA", "key_table", "load_scenario", "parse_scenario", "build_scenario",
           "apply_overrides", "parse_override", "Scene", "ResolvedNumerics", "resolve", "medium_of",
           "check_feasible", "InfeasibleScenarioError", "FeasibilityEstimate", "validity_warnings"]
