"""The ground station is the observer: nothing in gcs_estimator may import the simulator."""
import subprocess
import sys

from simlab.processes import REPO_ROOT

PROBE = """
import sys
import gcs_estimator.cli, gcs_estimator.runtime.experiment, gcs_estimator.runtime.service, gcs_estimator.runtime.replay
import gcs_estimator.control.flight, gcs_estimator.outputs.dashboard, gcs_estimator.laws.inertia
import gcs_estimator.laws.mass, gcs_estimator.laws.wind, gcs_estimator.estimation.filters, gcs_estimator.link.mavlink
import gcs_estimator.runtime.identify, gcs_estimator.logs.ulog, gcs_estimator.logs.tlog, gcs_estimator.logs.dataflash
leaked = sorted(m for m in sys.modules if m.split(".")[0] in ("sim_vehicle", "simlab"))
print(",".join(leaked))
"""


def test_ground_station_never_imports_the_simulator():
    """GIVEN a fresh interpreter WHEN every ground-station module is imported
    THEN no sim_vehicle (or simlab) module is loaded (the service cannot reach the simulator's truth by
    import)."""
    r = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=60,
                       cwd=REPO_ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "", f"gcs_estimator imported {r.stdout.strip()}"


SIM_PROBE = """
import sys
import sim_vehicle.cli, sim_vehicle.world, sim_vehicle.link.mavlink, sim_vehicle.physics
leaked = sorted(m for m in sys.modules if m.split(".")[0] in ("gcs_estimator", "simlab"))
print(",".join(leaked))
"""


def test_simulator_never_imports_the_ground_station_or_the_lab():
    """GIVEN a fresh interpreter WHEN the simulator's modules are imported
    THEN no gcs_estimator or simlab module is loaded (simlab may import both, not the reverse)."""
    r = subprocess.run([sys.executable, "-c", SIM_PROBE], capture_output=True, text=True, timeout=60,
                       cwd=REPO_ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "", f"sim_vehicle imported {r.stdout.strip()}"


SCHEMA_PROBE = """
import sys
import confschema, confschema.fields, confschema.tables, confschema.toml_files, confschema.docs
a = sorted(m for m in sys.modules if m.split(".")[0] in ("sim_vehicle", "gcs_estimator", "simlab"))
print(",".join(a))
"""


def test_the_schema_kit_is_neutral():
    """GIVEN a fresh interpreter WHEN the schema kit (shared by both packages) is imported THEN neither
    product package is loaded (confschema.docs imports their schemas only when it runs)."""
    r = subprocess.run([sys.executable, "-c", SCHEMA_PROBE], capture_output=True, text=True, timeout=60,
                       cwd=REPO_ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "", f"confschema imported {r.stdout.strip()}"


SIGNING_PROBE = """
import sys
import mavsign, mavsign.signing
a = sorted(m for m in sys.modules if m.split(".")[0] in ("sim_vehicle", "gcs_estimator", "simlab", "confschema"))
print(",".join(a))
"""


def test_the_signing_package_is_neutral():
    """GIVEN a fresh interpreter WHEN mavsign (MAVLink 2 signing, imported by both programs) is imported
    THEN neither product package (nor the lab) is loaded: the one signing module sits between them."""
    r = subprocess.run([sys.executable, "-c", SIGNING_PROBE], capture_output=True, text=True, timeout=60,
                       cwd=REPO_ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "", f"mavsign imported {r.stdout.strip()}"


CONFIG_PROBE = """
import sys
import gcs_estimator.config.load, gcs_estimator.config.vehicle_file
up = sorted(m for m in sys.modules if m == "gcs_estimator.cli" or m.startswith("gcs_estimator.runtime"))
import gcs_estimator.runtime.replay, gcs_estimator.runtime.experiment, gcs_estimator.runtime.service
up += sorted(m for m in sys.modules if m == "gcs_estimator.cli")
print(",".join(up))
"""


def test_runtime_never_imports_the_command_line():
    """cli imports runtime, runtime imports config, never back (load_configs lives in config/load.py)."""
    r = subprocess.run([sys.executable, "-c", CONFIG_PROBE], capture_output=True, text=True, timeout=60,
                       cwd=REPO_ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "", f"imported {r.stdout.strip()}"
