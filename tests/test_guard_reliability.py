"""The native guard of the Python FMUs under wrong use: bad fmi2Instantiate arguments, calls out of
the FMI 2.0 Co-Simulation state machine, bad fmi2DoStep arguments, FMU states.

pythonfmu's own binary crashed the host on several of these (a segfault, or an abort); every case runs in a
child process (FMPy's FMU2Slave and the raw fmi2Instantiate through ctypes): a crash is a failed
test, not a dead test run. One child per FMU and group of cases; it prints what each call returned
and logged as JSON, and the test checks the status, the key words of the message, and that the
instance works again after fmi2Reset.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

CHILD = textwrap.dedent(r'''
    import json, math, os, pathlib, shutil, sys, urllib.parse
    from ctypes import byref
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CoSimulation, \
        fmi2ModelExchange, fmi2False
    from fmpy.logging import addLoggerProxy

    fmu, mode, work = sys.argv[1], sys.argv[2], pathlib.Path(sys.argv[3])
    md = read_model_description(fmu)
    identifier = md.coSimulation.modelIdentifier
    folder = extract(fmu, unzipdir=str(work / "unzipped"))
    resources = pathlib.Path(folder, "resources")
    messages, results = [], {}

    def logger(component, instance, status, category, message):
        messages.append(message.decode("utf-8", "replace"))

    # one callbacks structure for the whole child, kept alive: FMPy's logger proxy is process-wide
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    addLoggerProxy(byref(callbacks))
    raw = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=identifier, instanceName="raw")

    def attempt(name, call, *args):
        before = len(messages)
        try:
            value = call(*args)
            results[name] = ["ok", messages[before:]]
            return value
        except FMICallException as exc:
            results[name] = [str(exc), messages[before:]]

    def variables(kind):
        return [v for v in md.modelVariables if v.type == kind]

    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]

    def run(s, t0=0.0, steps=3):
        """A normal start and a few steps: the outputs (they must be finite)."""
        s.setupExperiment(startTime=t0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        for k in range(steps):
            s.doStep(t0 + 0.01 * k, 0.01)
        values = s.getReal(outputs)
        assert all(math.isfinite(v) for v in values), values
        return values

    def works(name, s):
        """fmi2Reset, then a normal run: "ok" or the exception."""
        attempt(name, lambda: (s.reset(), run(s)))

    def slave(name="child"):
        s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=identifier, instanceName=name)
        s.instantiate(callbacks=callbacks)
        return s

    def instantiate(name, uri, guid=md.guid.encode(), kind=fmi2CoSimulation, instance=b"raw", then_run=False):
        before = len(messages)
        component = raw.fmi2Instantiate(instance, kind, guid, uri, byref(callbacks), fmi2False, fmi2False)
        outcome = "created" if component else "NULL"
        if component and then_run:
            raw.component, raw.callbacks = component, callbacks
            try:
                run(raw)
                outcome = "ran"
            except FMICallException as exc:
                outcome = str(exc)
        if component:
            raw.fmi2FreeInstance(component)
        results[name] = [outcome, messages[before:]]

    uri = resources.as_uri()  # file:///.../resources

    if mode == "instantiate":
        instantiate("NULL resources", None)
        instantiate("empty resources", b"")
        instantiate("http resources", b"http://example.org/resources")
        instantiate("another host", ("file://otherhost" + str(resources)).encode())
        instantiate("relative URI", b"file:resources")
        instantiate("/tmp", b"file:///tmp")
        instantiate("a folder that does not exist", (resources / "no_such_folder").as_uri().encode())
        instantiate("a file, not a folder", (resources / "slavemodule.txt").as_uri().encode())
        instantiate("a bad percent escape", (uri + "%zz").encode())
        instantiate("wrong GUID", uri.encode(), guid=b"{00000000-0000-0000-0000-000000000000}")
        instantiate("NULL GUID", uri.encode(), guid=None)
        instantiate("model exchange", uri.encode(), kind=fmi2ModelExchange)
        instantiate("NULL instance name", uri.encode(), instance=None)
        # the right folder, as FMI URIs may write it
        instantiate("file:///", uri.encode(), then_run=True)
        instantiate("file:/", ("file:" + str(resources)).encode(), then_run=True)
        instantiate("file://localhost/", ("file://localhost" + str(resources)).encode(), then_run=True)
        escaped = work / "guard dir é 100%"   # a space, UTF-8 and a '%' in the path
        shutil.copytree(folder, escaped)
        quoted = urllib.parse.quote(str(escaped / "resources")).replace("/resources", "/%72esources")
        instantiate("percent escapes", ("file://" + quoted).encode(), then_run=True)
        instantiate("percent escapes, localhost", ("file://localhost" + quoted).encode(), then_run=True)
        partial = work / "partial"   # what FMPy's simulate_fmu extracts: no modelDescription.xml
        shutil.copytree(resources, partial / "resources")
        instantiate("resources without a model description", (partial / "resources").as_uri().encode(),
                    then_run=True)
        instantiate("wrong GUID, resources without a model description", (partial / "resources").as_uri().encode(),
                    guid=b"{00000000-0000-0000-0000-000000000000}")

    elif mode == "cycles":
        bad = [None, b"", b"http://example.org/x", ("file://otherhost" + str(resources)).encode(), b"file:///tmp",
               (resources / "no_such_folder").as_uri().encode(), (uri + "%4").encode()]
        refused = 0
        for k in range(50):
            component = raw.fmi2Instantiate(b"cycle", fmi2CoSimulation, md.guid.encode(), bad[k % len(bad)],
                                            byref(callbacks), fmi2False, fmi2False)
            refused += not component
            raw.fmi2FreeInstance(component)  # NULL: ignored
            if k % 10 == 9:  # and a good one in between
                component = raw.fmi2Instantiate(b"good", fmi2CoSimulation, md.guid.encode(), uri.encode(),
                                                byref(callbacks), fmi2False, fmi2False)
                results[f"good {k}"] = [bool(component), []]
                raw.fmi2FreeInstance(component)
        results["refused"] = [refused, len(messages)]
        s = slave()
        works("works after the cycles", s)
        s.freeInstance()

    elif mode == "states":
        real = [v.valueReference for v in variables("Real") if v.causality == "input"][:1]
        integer = [v.valueReference for v in variables("Integer")][:1]
        boolean = [v.valueReference for v in variables("Boolean")][:1]
        string = [v.valueReference for v in variables("String")][:1]
        a = slave()
        attempt("getReal before initialisation", a.getReal, outputs)
        works("after getReal before initialisation", a)
        a.reset()
        attempt("doStep before initialisation", a.doStep, 0.0, 0.01)
        works("after doStep before initialisation", a)
        a.reset()
        attempt("terminate before initialisation", a.terminate)
        a.reset()
        attempt("exit before enter", a.exitInitializationMode)
        works("after exit before enter", a)
        a.reset(); a.setupExperiment(startTime=0.0); a.enterInitializationMode()
        attempt("enter twice", a.enterInitializationMode)
        works("after enter twice", a)
        a.reset(); a.setupExperiment(startTime=0.0); a.enterInitializationMode()
        attempt("setupExperiment in initialization mode", a.setupExperiment, None, 5.0)
        a.reset(); a.setupExperiment(startTime=0.0); a.enterInitializationMode()
        attempt("doStep in initialization mode", a.doStep, 0.0, 0.01)
        a.reset(); run(a)
        attempt("setupExperiment while stepping", a.setupExperiment, None, 5.0)
        attempt("doStep after a refused call", a.doStep, 0.03, 0.01)
        attempt("getReal in the error state", a.getReal, outputs)
        attempt("terminate in the error state", a.terminate)
        attempt("setReal after terminate in the error state", a.setReal, real, [0.0] * len(real))
        works("after setupExperiment while stepping", a)
        a.reset(); run(a); a.terminate()
        attempt("doStep after terminate", a.doStep, 0.03, 0.01)
        a.reset(); run(a); a.terminate()
        attempt("getReal after terminate", a.getReal, outputs)
        attempt("terminate twice", a.terminate)
        for kind, vrs, value in (("Real", real, 0.0), ("Integer", integer, 1), ("Boolean", boolean, False),
                                 ("String", string, "x")):
            a.reset(); run(a); a.terminate()
            attempt(f"set{kind} after terminate", getattr(a, f"set{kind}"), vrs, [value] * len(vrs))
        works("after the setters after terminate", a)
        for label, t, h in [("h = 0", 0.0, 0.0), ("h < 0", 0.0, -0.01), ("h = nan", 0.0, math.nan),
                            ("h = inf", 0.0, math.inf), ("t = nan", math.nan, 0.01), ("t = -inf", -math.inf, 0.01),
                            ("t + h = inf", 1e308, 1e308)]:
            a.reset(); run(a)
            attempt("doStep " + label, a.doStep, t, h)
            attempt("doStep " + label + ", then a good step", a.doStep, 0.03, 0.01)
        works("after the bad steps", a)
        # NULL arrays and state pointers: pythonfmu would read or write through them
        a.reset(); run(a)
        attempt("setReal with NULL arrays", a.fmi2SetReal, a.component, None, 1, None)
        a.reset(); run(a)
        attempt("getFMUstate with a NULL pointer", a.fmi2GetFMUstate, a.component, None)
        a.reset(); run(a)
        attempt("setFMUstate with NULL", a.fmi2SetFMUstate, a.component, None)
        works("after the NULL pointers", a)
        # FMU states carry the state machine's state
        a.reset()
        before_init = a.getFMUstate()
        run(a, steps=2)
        stepping = a.getFMUstate()
        a.doStep(0.02, 0.01)
        ahead = a.getReal(outputs)
        attempt("doStep h = 0 before setFMUstate", a.doStep, 0.03, 0.0)
        attempt("setFMUstate leaves the error state", a.setFMUstate, stepping)
        attempt("doStep after setFMUstate", a.doStep, 0.02, 0.01)
        results["replay equals the first run"] = [a.getReal(outputs) == ahead, []]
        attempt("setFMUstate with a state saved before initialisation", a.setFMUstate, before_init)
        attempt("doStep after restoring a state saved before initialisation", a.doStep, 0.03, 0.01)
        a.setFMUstate(before_init)
        attempt("a normal start after restoring it", run, a)
        saved = {name: a.serializeFMUstate(state) for name, state in (("before", before_init), ("stepping", stepping))}
        a.freeFMUstate(before_init)
        a.freeFMUstate(stepping)
        a.reset()
        restored = a.deSerializeFMUstate(saved["stepping"])
        attempt("setFMUstate of a deserialised state saved while stepping", a.setFMUstate, restored)
        attempt("doStep after it", a.doStep, 0.02, 0.01)
        results["replay from bytes equals the first run"] = [a.getReal(outputs) == ahead, []]
        a.freeFMUstate(restored)
        restored = a.deSerializeFMUstate(saved["before"])
        a.setFMUstate(restored)
        attempt("doStep after a deserialised state saved before initialisation", a.doStep, 0.0, 0.01)
        a.freeFMUstate(restored)
        forged = bytearray(saved["stepping"])
        forged[7] = 16  # the error state
        a.reset()
        attempt("deSerializeFMUstate of forged bytes", a.deSerializeFMUstate, bytes(forged))
        works("after the FMU states", a)
        a.terminate()
        a.freeInstance()

    print(json.dumps(results))
''')


def run_child(fmu, mode: str, tmp_path) -> dict:
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    done = subprocess.run([sys.executable, str(script), str(fmu), mode, str(tmp_path)], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, f"the child died (exit {done.returncode}):\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return json.loads(done.stdout.strip().splitlines()[-1])


def expect_error(results: dict, name: str, *words: str) -> None:
    """The call failed with fmi2Error and one message has all `words`."""
    status, messages = results[name]
    assert "failed with status 3" in status, (name, results[name])
    assert any(all(w in m for w in words) for m in messages), (name, words, messages)


def expect_ok(results: dict, name: str) -> None:
    assert results[name][0] == "ok", (name, results[name])


@pytest.fixture(params=["estimator_fmu", "plant_fmu"])
def fmu(request):
    return request.getfixturevalue(request.param)


def test_bad_instantiation_is_null_with_a_message(fmu, tmp_path):
    results = run_child(fmu, "instantiate", tmp_path)
    refused = {
        "NULL resources": ["fmi2Instantiate: the resource location is NULL"],
        "empty resources": ["fmi2Instantiate: the resource location is empty"],
        "http resources": ["http://example.org/resources", "is not a file: URI"],
        "another host": ["names the host 'otherhost'"],
        "relative URI": ["file:resources", "is not an absolute file: URI"],
        "/tmp": ["the resource location file:///tmp is not this FMU's resources folder (no slavemodule.txt in /tmp)"],
        "a folder that does not exist": ["is not this FMU's resources folder", "no_such_folder does not exist"],
        "a file, not a folder": ["is not this FMU's resources folder", "slavemodule.txt is not a folder"],
        "a bad percent escape": ["invalid percent escape", "%zz"],
        "wrong GUID": ["GUID {00000000-0000-0000-0000-000000000000} does not match this FMU's"],
        "NULL GUID": ["GUID (NULL) does not match this FMU's"],
        # the GUID is compiled into the guard: checked even where the host extracted no model description
        "wrong GUID, resources without a model description": ["GUID {00000000-0000-0000-0000-000000000000} does not "
                                                               "match this FMU's"],
        "model exchange": ["is a Co-Simulation FMU only"],
        "NULL instance name": ["the instance name is NULL or empty"],
    }
    for name, words in refused.items():
        outcome, messages = results[name]
        assert outcome == "NULL", (name, results[name])
        assert any(all(w in m for w in words) for m in messages), (name, words, messages)
    for name in ("file:///", "file:/", "file://localhost/", "percent escapes", "percent escapes, localhost",
                 "resources without a model description"):
        assert results[name][0] == "ran", (name, results[name])


def test_fifty_bad_instantiations_in_one_process_do_not_crash(fmu, tmp_path):
    results = run_child(fmu, "cycles", tmp_path)
    refused, logged = results["refused"]
    assert refused == 50 and logged >= 50
    assert all(results[f"good {k}"][0] for k in (9, 19, 29, 39, 49))
    expect_ok(results, "works after the cycles")


def test_state_machine_and_step_arguments_are_checked(fmu, tmp_path):
    results = run_child(fmu, "states", tmp_path)
    not_allowed = "is not allowed while the instance is"
    errors = {
        "getReal before initialisation": ["fmi2GetReal", not_allowed, "instantiated"],
        "doStep before initialisation": ["fmi2DoStep", not_allowed, "instantiated"],
        "terminate before initialisation": ["fmi2Terminate", not_allowed, "instantiated"],
        "exit before enter": ["fmi2ExitInitializationMode", not_allowed, "instantiated"],
        "enter twice": ["fmi2EnterInitializationMode", not_allowed, "initialization mode"],
        "setupExperiment in initialization mode": ["fmi2SetupExperiment", not_allowed, "initialization mode"],
        "doStep in initialization mode": ["fmi2DoStep", not_allowed, "initialization mode"],
        "setupExperiment while stepping": ["fmi2SetupExperiment", not_allowed, "stepping"],
        "doStep after a refused call": ["fmi2DoStep refused: the instance is in the error state"],
        "setReal after terminate in the error state": ["fmi2SetReal refused: the instance is in the error state"],
        "doStep after terminate": ["fmi2DoStep", not_allowed, "terminated"],
        "terminate twice": ["fmi2Terminate", not_allowed, "terminated"],
        "setReal after terminate": ["fmi2SetReal", not_allowed, "terminated"],
        "setInteger after terminate": ["fmi2SetInteger", not_allowed, "terminated"],
        "setBoolean after terminate": ["fmi2SetBoolean", not_allowed, "terminated"],
        "setString after terminate": ["fmi2SetString", not_allowed, "terminated"],
        "setReal with NULL arrays": ["fmi2SetReal: NULL value reference or value array"],
        "getFMUstate with a NULL pointer": ["fmi2GetFMUstate: NULL state pointer"],
        "setFMUstate with NULL": ["fmi2SetFMUstate: NULL is not an FMU state"],
        "doStep after restoring a state saved before initialisation": ["fmi2DoStep", not_allowed, "instantiated"],
        "doStep after a deserialised state saved before initialisation": ["fmi2DoStep", not_allowed, "instantiated"],
        "deSerializeFMUstate of forged bytes": ["fmi2DeSerializeFMUstate: the bytes are not a state of"],
    }
    for label in ("h = 0", "h < 0", "h = nan", "h = inf", "t = nan", "t = -inf", "t + h = inf"):
        errors[f"doStep {label}"] = ["fmi2DoStep: communication point", "both must be finite and the step > 0"]
        errors[f"doStep {label}, then a good step"] = ["fmi2DoStep refused: the instance is in the error state"]
    for name, words in errors.items():
        expect_error(results, name, *words)
    for name in ("getReal in the error state", "terminate in the error state", "getReal after terminate",
                 "setFMUstate leaves the error state", "doStep after setFMUstate",
                 "setFMUstate with a state saved before initialisation", "a normal start after restoring it",
                 "setFMUstate of a deserialised state saved while stepping", "doStep after it"):
        expect_ok(results, name)
    assert results["replay equals the first run"][0] and results["replay from bytes equals the first run"][0]
    for name in [n for n in results if n.startswith("after ")]:  # fmi2Reset, then a normal run
        expect_ok(results, name)
    assert len([n for n in results if n.startswith("after ")]) == 9
