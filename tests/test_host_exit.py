"""What the FMUs leave behind in a host process: its heap intact at exit, after unloading and loading
the FMU again, and any instance name a host may pass.

- under valgrind (memcheck), a Python host that four times loads each FMU's binaries, instantiates,
  steps and frees an instance, and unloads them (dlclose: none is left mapped), then exits: no
  invalid read,
  write or free in a frame of the FMU's binaries (pythonfmu 0.7's binary, which the Python FMUs
  shipped before, released a static object twice at every exit: an invalid read in its library
  destructor);
- the project's C host, with glibc's tcache off (which makes glibc notice a corrupted heap at once),
  runs each Python FMU on the first 2 s of its committed cross-check inputs (the plant's outputs,
  for the estimator) 20 times: every run exits 0 and writes the same outputs (with pythonfmu's
  binary, the estimator's runs aborted at exit in 10 of 10);
- instance names that are not UTF-8, 1 MB long, or hold control characters: each FMU instantiates,
  steps and frees, and the host's logger gets the name's bytes back as given.

Every case runs in a child process: a crash is a failed test.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
import zipfile

import pytest

from fmu_build import ROOT
from fmu_build.c_host import build_test_host
from harness.native_host import fmu_requirements, python_environment

REFERENCES = ROOT / "tests" / "reference_results"

LOAD_FREE_RELOAD = textwrap.dedent(r'''
    import math, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmu, folder = sys.argv[1], sys.argv[2]
    md = read_model_description(fmu)
    extract(fmu, unzipdir=folder)
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]

    def mapped():
        """The FMU's binaries this process has loaded."""
        with open("/proc/self/maps") as maps:
            return {line.split()[-1] for line in maps if folder + "/binaries/" in line}

    for k in range(4):  # each loads the binaries, runs an instance, frees it and unloads them
        s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=f"instance{k}")
        s.instantiate()
        assert mapped(), "the FMU's binary is not loaded"
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        for j in range(3):
            s.doStep(0.01 * j, 0.01)
        values = s.getReal(outputs)
        assert all(math.isfinite(v) for v in values), values
        s.terminate()
        s.freeInstance()  # FMPy unloads the FMU's binary here (dlclose)
        assert not mapped(), f"still loaded after dlclose: {sorted(mapped())}"
    print("done", flush=True)
''')

# memcheck's reports of a memory error (leaks are not asked for)
MEMORY_ERRORS = ("Invalid read", "Invalid write", "Invalid free", "Mismatched free", "Source and destination overlap",
                 "Conditional jump or move depends on uninitialised", "Use of uninitialised value")


def errors_in(log: str, folder: str) -> list[str]:
    """The memory errors of a valgrind log that have a frame in the FMU's binaries (under `folder`)."""
    blocks = re.split(r"\n==\d+== \n", log)
    return [block for block in blocks
            if any(kind in block for kind in MEMORY_ERRORS) and f"{folder}/binaries/" in block]


@pytest.fixture(params=["estimator_fmu", "plant_fmu", "native_fmu"])
def any_fmu(request):
    return request.getfixturevalue(request.param)


def test_the_heap_is_intact_at_exit_and_after_unloading_and_loading_again(any_fmu, tmp_path):
    valgrind = shutil.which("valgrind")
    assert valgrind, "valgrind is missing: tools/install-system-packages installs it"
    script, folder = tmp_path / "child.py", tmp_path / "unzipped"
    script.write_text(LOAD_FREE_RELOAD)
    log = tmp_path / "valgrind.log"
    done = subprocess.run([valgrind, "--tool=memcheck", f"--log-file={log}", sys.executable, str(script),
                           str(any_fmu), str(folder)], capture_output=True, text=True, timeout=600, cwd=tmp_path,
                          env={**os.environ, "PYTHONMALLOC": "malloc"})  # every object on glibc's heap
    text = log.read_text()
    assert "ERROR SUMMARY" in text, text[-2000:]  # valgrind ran the child to its end
    assert done.returncode == 0 and done.stdout.strip().endswith("done"), \
        f"exit {done.returncode}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
    found = errors_in(text, str(folder))
    assert not found, f"{len(found)} memory error(s) in the FMU's binaries:\n" + "\n\n".join(found[:3])


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    return build_test_host("linux64", tmp_path_factory.mktemp("host"))


@pytest.mark.parametrize("fmu_name", ["estimator_fmu", "plant_fmu"])
def test_a_c_host_with_glibc_tcache_off_exits_cleanly_every_time(fmu_name, request, c_host, tmp_path):
    fmu = request.getfixturevalue(fmu_name)
    unzipped = tmp_path / "fmu"
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(unzipped)
    inputs = tmp_path / "inputs.csv"  # the first 2 s of the cross-check inputs: it is the exit that is tested
    inputs.write_text("".join((REFERENCES / fmu.stem / "cross_check_in.csv").read_text().splitlines(True)[:201]))
    env = {**python_environment(fmu_requirements(fmu)), "GLIBC_TUNABLES": "glibc.malloc.tcache_count=0"}
    outputs = set()
    for run in range(20):
        out = tmp_path / f"out{run}.csv"
        done = subprocess.run([str(c_host), str(unzipped), str(inputs), str(out)], capture_output=True, text=True,
                              timeout=120, env=env)
        assert done.returncode == 0, f"run {run + 1} of 20: exit {done.returncode}\n{done.stderr[-2000:]}"
        outputs.add(out.read_text())
    assert len(outputs) == 1 and len(next(iter(outputs)).splitlines()) == 201


INSTANCE_NAMES = textwrap.dedent(r'''
    import json, math, sys
    from ctypes import byref
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CoSimulation, fmi2False, \
        fmi2True
    from fmpy.logging import addLoggerProxy

    fmu, folder = sys.argv[1], sys.argv[2]
    md = read_model_description(fmu)
    extract(fmu, unzipdir=folder)
    resources = ("file://" + folder + "/resources").encode()
    names = {"not UTF-8": b"\xff\xfeinst", "1 MB": b"n" * 1_000_000,
             "control characters": b"a\x01\x07\x1b[31m\nb\tc\x7f%s%n", "Latin-1": "Fahrzeug \xe4".encode("latin-1")}
    logged = []

    def logger(component, instance, status, category, message):
        logged.append(instance)

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    addLoggerProxy(byref(callbacks))
    raw = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier)
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    results = {}
    for label, name in names.items():
        del logged[:]
        component = raw.fmi2Instantiate(name, fmi2CoSimulation, md.guid.encode(), resources, byref(callbacks),
                                        fmi2False, fmi2True)
        if not component:
            results[label] = ["NULL", len(logged)]
            continue
        raw.component, raw.callbacks = component, callbacks
        raw.setupExperiment(startTime=0.0)
        raw.enterInitializationMode()
        raw.exitInitializationMode()
        raw.doStep(0.0, 0.01)
        finite = all(math.isfinite(v) for v in raw.getReal(outputs))
        try:
            raw.fmi2DoStep(component, 0.01, 0.0, fmi2True)  # h = 0: an error, logged with the name
            refused = 0
        except FMICallException as exc:
            refused = exc.status
        raw.fmi2Terminate(component)
        raw.fmi2FreeInstance(component)
        results[label] = ["ran" if finite and refused == 3 else f"finite {finite}, h = 0: status {refused}",
                          len(logged), all(n == name for n in logged)]
    print(json.dumps(results))
''')


def test_any_instance_name_is_used_as_given(any_fmu, tmp_path):
    script = tmp_path / "child.py"
    script.write_text(INSTANCE_NAMES)
    done = subprocess.run([sys.executable, str(script), str(any_fmu), str(tmp_path / "unzipped")],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, f"the child died (exit {done.returncode}):\n{done.stderr[-3000:]}"
    results = json.loads(done.stdout.strip().splitlines()[-1])
    for label in ("not UTF-8", "1 MB", "control characters", "Latin-1"):
        outcome, messages, as_given = results[label]
        # the refused step's message, and any other, with the host's name for the instance
        assert outcome == "ran" and messages > 0 and as_given, (label, results[label])
