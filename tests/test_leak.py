"""Memory per fmi2Instantiate/fmi2FreeInstance cycle of the Python FMUs (each measured in a child process).

pythonfmu 0.7 runs the slave script a second time in every fmi2Instantiate (to find the
Fmi2Slave subclass) and never frees the class of that run. With a new `ModuleScope` per run,
every instance imported, and kept, two new copies of the project's packages: RSS grew 126 MB
(estimator) and 171 MB (plant) over 200 cycles. With one scope per resources/ folder
(`ModuleScope.of`) the growth was 17 MB and 9 MB: what is left is pythonfmu's own class and code
objects per instance (about 85 kB and 45 kB). Bound: 40 MB over 200 cycles after 20 warm-up
cycles, in one unzip folder (a regression to one copy of the packages per instance gives ~80 MB).
A host that extracts the FMU anew for every instance still leaks about 0.4 MB a folder inside
pythonfmu (README, known limits).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

CYCLES, WARMUP = 200, 20
BOUND_MB = 40.0

CHILD = r"""
import json, os, sys, tempfile
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

fmu_path, cycles, warmup = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
page = os.sysconf("SC_PAGE_SIZE")

def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * page / 2**20

md = read_model_description(fmu_path)
folder = extract(fmu_path, unzipdir=tempfile.mkdtemp(prefix="leak_test_"))

def cycle():
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="leak", fmiCallLogger=None)
    fmu.instantiate(loggingOn=False)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    for k in range(3):
        fmu.doStep(currentCommunicationPoint=k * 0.01, communicationStepSize=0.01)
    fmu.terminate()
    fmu.freeInstance()  # FMPy also unloads the library here

for _ in range(warmup):
    cycle()
before = rss_mb()
for _ in range(cycles):
    cycle()
print(json.dumps({"growth_mb": rss_mb() - before}))
"""


@pytest.mark.parametrize("fixture", ["estimator_fmu", "plant_fmu"])
def test_instantiate_free_cycles_do_not_leak(request, fixture):
    fmu = request.getfixturevalue(fixture)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # the FMU's own copies only
    done = subprocess.run([sys.executable, "-c", CHILD, str(fmu), str(CYCLES), str(WARMUP)],
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    growth = json.loads(done.stdout.strip().splitlines()[-1])["growth_mb"]
    assert growth < BOUND_MB, (f"{fmu.name}: RSS grew {growth:.1f} MB over {CYCLES} instantiate/free cycles "
                               f"(bound {BOUND_MB} MB): does each instance keep a copy of the packages?")
