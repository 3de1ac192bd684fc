"""Memory per fmi2Instantiate/fmi2FreeInstance cycle of the Python FMUs (each measured in a child process).

The FMU's binary (`native/python_slave.c`) imports the slave script anew in every
fmi2Instantiate. With a new `ModuleScope` per import, every instance would import, and keep, new
copies of the project's packages (RSS grew 126 MB for the estimator and 171 MB for the plant over
200 cycles, measured with pythonfmu's binary). With one scope per resources/ folder
(`ModuleScope.of`) and the project's own binary, the growth over 200 cycles after 20 warm-up
cycles, in one unzip folder, measured 1.9 MB and 0.3 MB (pythonfmu 0.7's binary, which kept the
class and code objects of a second run of the script per instance: 24 MB and 10 MB). Bound: 6 MB,
which either regression exceeds.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

CYCLES, WARMUP = 200, 20
BOUND_MB = 6.0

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


CACHE_CHILD = r"""
import json, shutil, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

fmu_path = sys.argv[1]
md = read_model_description(fmu_path)

def cycle():  # as FMPy's simulate_fmu does it: extract, instantiate, free, remove the folder
    folder = extract(fmu_path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="cache", fmiCallLogger=None)
    fmu.instantiate(loggingOn=False)
    fmu.freeInstance()
    shutil.rmtree(folder)

cycle()
before = len(sys.path_importer_cache)
for _ in range(10):
    cycle()
print(json.dumps({"growth": len(sys.path_importer_cache) - before}))
"""


@pytest.mark.parametrize("fixture", ["estimator_fmu", "plant_fmu"])
def test_an_fmu_extracted_anew_each_time_leaves_no_importer_behind(request, fixture):
    # Python keeps an importer for every folder on sys.path it imported from (sys.path_importer_cache):
    # one for the resources/ folder and one per package folder in it, for every unzip folder
    fmu = request.getfixturevalue(fixture)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run([sys.executable, "-c", CACHE_CHILD, str(fmu)], env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1])["growth"] <= 0  # 29 when each folder left three
