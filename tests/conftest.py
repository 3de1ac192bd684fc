"""Shared fixtures: the real FMU, built once per test session into a temporary folder."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load_build_module():
    spec = importlib.util.spec_from_file_location("build_fmu", ROOT / "build_fmu.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["build_fmu"] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def build_module():
    return _load_build_module()


@pytest.fixture(scope="session")
def estimator_fmu(tmp_path_factory, build_module) -> Path:
    """dist/ContactForceEstimator.fmu built by build_fmu.py (units added, FMPy-validated)."""
    return build_module.build_estimator(tmp_path_factory.mktemp("dist"))


@pytest.fixture(scope="session")
def plant_fmu(tmp_path_factory, build_module) -> Path:
    """dist/TruckPlant.fmu built by build_fmu.py."""
    return build_module.build_plant(tmp_path_factory.mktemp("plant"))


@pytest.fixture(scope="session")
def mining_truck():
    from truck_contact_forces import load_vehicle_parameters
    return load_vehicle_parameters("mining_truck_76t")


@pytest.fixture(scope="session")
def road_truck():
    from truck_contact_forces import load_vehicle_parameters
    return load_vehicle_parameters("road_truck_18t")
