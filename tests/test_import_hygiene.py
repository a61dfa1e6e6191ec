"""The dependency arrow: `sim` never imports `groundstation`; the headless core never
imports `textual`. Each module is imported in a fresh interpreter and sys.modules checked."""

import pkgutil
import subprocess
import sys

import pytest

import groundstation
import sim


def sim_modules():
    return sorted(m.name for m in pkgutil.walk_packages(sim.__path__, "sim."))


@pytest.mark.parametrize("module", sim_modules())
def test_sim_does_not_import_groundstation_or_textual(module):
    code = (
        f"import sys, {module}; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('groundstation', 'textual')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stdout + done.stderr


def core_modules():
    return sorted(
        m.name
        for m in pkgutil.walk_packages(groundstation.__path__, "groundstation.")
        if not m.name.startswith("groundstation.tui")
    )


@pytest.mark.parametrize("module", core_modules())
def test_the_ground_station_core_does_not_import_textual(module):
    code = (
        f"import sys, {module}; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('textual', 'textual_plotext')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stdout + done.stderr
