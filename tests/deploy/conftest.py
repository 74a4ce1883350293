"""Fixtures of the deployment tests: one set of trial certificates for the whole run, and a
fresh copy of the shipped configs beside them for each test."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.deploy.rig import deploy_copy, make_certs

# The addresses of the two-host test's namespaces, and loopback.
PLANT_HOST = "10.77.0.1"
CONTROLLER_HOST = "10.77.0.2"
HOSTS = ("localhost", "127.0.0.1", PLANT_HOST, CONTROLLER_HOST)


@pytest.fixture(scope="session")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_certs(tmp_path_factory.mktemp("certs"), HOSTS)


@pytest.fixture
def deploy(tmp_path: Path, certs: Path) -> Path:
    """deploy/*.json5 and the dictionary, with the certificates in ./certs beside them."""
    return deploy_copy(tmp_path / "deploy", certs)
