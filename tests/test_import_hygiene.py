"""The packages' import rules (docs/architecture.md), proven at run time: each module is
imported in a fresh interpreter and sys.modules checked for what it must not load.

- `common` (the layer both sides share) loads neither side, nor numba, nor Textual;
- `asctec`'s codec loads only `common`; the vehicle side (`sim`, `autopilot`, `bridge`,
  the LLP emulator `asctec.emulator`) never loads the ground station or Textual;
- no `groundstation` module loads the simulator or numba: flying a real vehicle (`fly
  --connect`, the terminal UI with --connect) never does; only the embedded vehicle's path
  does, when it runs (`open_session` without a URL, the `sim` and `bridge` subcommands);
- the ground station's core (all but `groundstation.tui`) never loads Textual;
- `hummingbird`, the Python API, loads both sides (it is their one import) but never Textual.

One interpreter per package imports the third-party libraries that none of its rules ban
(most of the cost of a module's check), then forks a child per module: each child starts from
that bare interpreter, as a fresh one would, but without paying for numpy and scipy again.
"""

import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import asctec
import autopilot
import bridge
import common
import groundstation
import hummingbird
import sim

ROOT = Path(__file__).resolve().parents[1]
VEHICLE_SIDE = ("sim", "autopilot", "bridge", "asctec")
FORBIDDEN = {
    "common": (*VEHICLE_SIDE, "groundstation", "numba", "textual"),
    "asctec": ("sim", "autopilot", "bridge", "groundstation", "numba", "textual"),
    "sim": ("groundstation", "textual"),
    "autopilot": ("groundstation", "textual"),
    "bridge": ("groundstation", "textual"),
    "groundstation": (*VEHICLE_SIDE, "numba"),
    "hummingbird": ("textual",),
}
EMULATOR_FORBIDDEN = ("groundstation", "textual")
"""The LLP emulator wraps the simulated vehicle: the vehicle side's rules."""
CORE_FORBIDDEN = ("textual", "textual_plotext")
PACKAGES = (common, asctec, sim, autopilot, bridge, groundstation, hummingbird)


def modules(package: object) -> list[str]:
    return sorted(m.name for m in pkgutil.walk_packages(package.__path__, package.__name__ + "."))


def forbidden(module: str) -> tuple[str, ...]:
    if module == "asctec.emulator" or module.startswith("asctec.emulator."):
        return EMULATOR_FORBIDDEN
    rules = FORBIDDEN[module.split(".", maxsplit=1)[0]]
    if module.startswith("groundstation.") and not module.startswith("groundstation.tui"):
        rules += CORE_FORBIDDEN
    return rules


def loaded(code: str, banned: tuple[str, ...]) -> tuple[int, str]:
    """Run `code`, then list the loaded modules whose top level is in `banned`."""
    check = (
        f"{code}\nimport sys\nbad = sorted(m for m in sys.modules "
        f"if m.split('.')[0] in {banned!r})\nprint(bad)\nsys.exit(1 if bad else 0)"
    )
    done = subprocess.run(
        [sys.executable, "-c", check], check=False, capture_output=True, text=True, timeout=120
    )
    return done.returncode, done.stdout + done.stderr


VEHICLE_PRELOAD = ("numpy", "scipy.optimize", "scipy.signal", "pymavlink.mavutil", "numba")
PRELOAD = {
    "common": ("numpy", "pymavlink.mavutil"),
    "asctec": ("numpy", "pymavlink.mavutil"),
    "sim": VEHICLE_PRELOAD,
    "autopilot": VEHICLE_PRELOAD,
    "bridge": VEHICLE_PRELOAD,
    "groundstation": ("numpy", "scipy.optimize", "scipy.signal", "pymavlink.mavutil"),
    "hummingbird": VEHICLE_PRELOAD,
}
"""Per package: third-party libraries its rules allow and that load nothing a rule bans."""

FORK_SERVER = """
import json, os, signal, sys
preload, checks = json.loads(sys.argv[1])
for lib in preload:
    __import__(lib)
found = {}
for module, banned in checks:
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        signal.alarm(60)  # an import that hangs ends its child, not the test run
        try:
            __import__(module)
            bad = sorted(m for m in sys.modules if m.split('.')[0] in banned)
        except BaseException as e:
            bad = [f'the import failed: {e!r}']
        os.write(w, json.dumps(bad).encode())
        os._exit(0)
    os.close(w)
    with os.fdopen(r, 'rb') as pipe:
        data = pipe.read()
    status = os.waitpid(pid, 0)[1]
    found[module] = json.loads(data) if data else [f'the child died: wait status {status}']
print(json.dumps(found))
"""


@pytest.fixture(scope="module")
def banned_loads() -> dict[str, list[str]]:
    """Every module of the packages -> the banned modules its import loaded."""
    children = []
    for package in PACKAGES:
        checks = [(m, forbidden(m)) for m in modules(package)]
        arg = json.dumps([PRELOAD[package.__name__], checks])
        command = [sys.executable, "-c", FORK_SERVER, arg]
        pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE}
        children.append(subprocess.Popen(command, text=True, **pipes))
    found: dict[str, list[str]] = {}
    for child in children:
        try:
            out, err = child.communicate(timeout=300)
        finally:
            child.kill()
        assert child.returncode == 0, err
        found.update(json.loads(out))
    return found


@pytest.mark.parametrize("module", [m for p in PACKAGES for m in modules(p)])
def test_a_module_loads_nothing_its_package_may_not(module, banned_loads):
    assert banned_loads[module] == []


def test_fly_connect_loads_no_simulator():
    """`groundstation fly MISSION --connect URL` to a vehicle that is not there: the whole
    path up to the link, and the failure, without `sim` or numba."""
    code = (
        "import groundstation.flight.session as s\ns.CONNECT_TIMEOUT = 0.3\n"
        "from groundstation.cli import main\n"
        f"status = main(['fly', {str(ROOT / 'missions/smoke.toml')!r}, '--connect', "
        "'udpin:127.0.0.1:14998', '--log-dir', __import__('tempfile').mkdtemp()])\n"
        "assert status == 3, status"
    )
    status, out = loaded(code, (*VEHICLE_SIDE, "numba"))
    assert status == 0, out


def test_the_embedded_vehicle_is_the_simulator():
    """The one path that does load it (a guard that the test above can fail)."""
    code = (
        "import math\nfrom groundstation.flight.session import open_session\n"
        "s = open_session(None, math.inf)\ns.close()"
    )
    status, out = loaded(code, ("sim",))
    assert status == 1 and "sim.vehicle" in out, out
