"""The native estimator's equations, generated in C from the Python source (model-based design).

The equations of `docs/method.md` exist once, in the estimator's Python source. Each function
listed in `GENERATED` is traced through CasADi's symbolic `SX` type (the same Python code that
runs on floats in the Python FMU, operation by operation) and written out as C by CasADi's
`CodeGenerator`; the native FMU's sources get the result at build time:

- `estimator_equations_impl.h`: CasADi's C, one function `eq_<name>(arg, res, iw, w, mem)` per
  entry (hidden from the FMU's exports);
- `estimator_equations.h`: includes it, and a typed C wrapper per entry, named as the Python
  function, with its Python arguments in their order (an object argument, such as the vehicle
  parameters, is a pointer to the C struct of the spec, its fields read by the names the Python
  code reads); one result is returned, several come back through pointers, in the order the
  Python function returns them.

The core (`estimator_core.c`) includes the header, so the equations are compiled in its
translation unit, where the compiler inlines them into their callers (as a separate file, the
calls through CasADi's argument arrays cost the C test host about 8 % of its steps per second).

Nothing here is committed: `python build_fmu.py` writes both files into the FMU's `sources/`
(and the tests into their build folders). CasADi evaluates each operation as written (no
reassociation, no contraction), so the C gives the Python's values bitwise on linux64, where
both use the same libm; `tests/test_native_core.py` and `tests/test_native_fmu.py` check it.
CasADi is needed at build time only; the generated C is plain C99.
"""

from __future__ import annotations

import functools
import inspect
import sys
from dataclasses import dataclass
from pathlib import Path

from . import FMU_SRC, BuildError

if str(FMU_SRC) not in sys.path:  # the cores, when the project is not installed
    sys.path.insert(0, str(FMU_SRC))

from truck_contact_forces import payload, reconstruction, wheel_model  # noqa: E402
from truck_contract import vehicle_model  # noqa: E402
from truck_contract.vehicle import VehicleParameters  # noqa: E402

SOURCE_NAME, HEADER_NAME = "estimator_equations_impl.h", "estimator_equations.h"


@dataclass(frozen=True)
class Generated:
    """One Python function generated in C: `objects` maps each argument that is an object (its
    attributes read as inputs) to the C struct type the wrapper takes a pointer to."""

    function: object
    outputs: tuple[str, ...]
    objects: tuple[tuple[str, str], ...] = ()


GENERATED = (
    Generated(reconstruction.axle_loads, ("F_z_f", "F_z_r"), (("p", "VehicleParameters"),)),
    Generated(reconstruction.longitudinal_forces, ("F_x_f", "F_x_r"), (("p", "VehicleParameters"),)),
    Generated(reconstruction.lateral_forces_lateral_mode, ("F_y_f", "F_y_r"), (("p", "PayloadState"),)),
    Generated(reconstruction.lateral_forces_paper_mode, ("F_y_f", "F_y_r"), (("p", "PayloadState"),)),
    Generated(reconstruction.axle_vertical_forces, ("F_z_l", "F_z_r")),
    Generated(vehicle_model.front_axle_lateral_force, ("F_y",)),
    Generated(wheel_model.wheel_filter_load, ("load",)),
    Generated(wheel_model.wheel_constants, ("inverse_inertia", "inverse_radius", "inertia_over_radius_squared",
                                            "stiffness_per_load", "inverse_sigma", "half_radius_over_inertia")),
    Generated(payload.static_spring_loads, ("spring_front", "spring_rear"), (("vehicle", "VehicleParameters"),)),
    Generated(payload.payload_roll_lever, ("lever",), (("vehicle", "VehicleParameters"),)),
)

# The Python classes of the C structs, whose properties (computed from fields) are evaluated while tracing
PYTHON_CLASSES = {"VehicleParameters": VehicleParameters}


class _Attributes:
    """An object argument while tracing: each field the code reads becomes a symbol; a property of
    its Python class (`PYTHON_CLASSES`) is evaluated on those symbols."""

    def __init__(self, name: str, casadi, python_class=None):
        self._name, self._casadi, self._class, self.read = name, casadi, python_class, {}

    def __getattr__(self, attribute: str):
        if attribute.startswith("_"):
            raise AttributeError(attribute)
        computed = getattr(self._class, attribute, None)
        if isinstance(computed, property):
            return computed.fget(self)
        if attribute not in self.read:
            self.read[attribute] = self._casadi.SX.sym(f"{self._name}.{attribute}")
        return self.read[attribute]


def _casadi():
    try:
        import casadi
    except ImportError as exc:
        raise BuildError("CasADi is not installed: the native FMU's equations are generated with it "
                         "(python -m pip install .)") from exc
    try:
        casadi.GlobalOptions.setNumpyMode(-1)  # numpy's sin and cos of a symbol give symbols, quietly
    except AttributeError:
        pass
    return casadi


def _trace(entry: Generated, casadi):
    """(CasADi Function, [(argument, C type or None, [attribute, ...])]) of one entry."""
    objects = dict(entry.objects)
    arguments, symbols = [], []
    for name in inspect.signature(entry.function).parameters:
        arguments.append((name, objects.get(name)))
        symbols.append(_Attributes(name, casadi, PYTHON_CLASSES.get(objects[name])) if name in objects
                       else casadi.SX.sym(name))
    results = entry.function(*symbols)
    results = results if isinstance(results, tuple) else (results,)
    if len(results) != len(entry.outputs):
        raise BuildError(f"{entry.function.__name__} returns {len(results)} values, {len(entry.outputs)} named")
    inputs, names, layout = [], [], []
    for (name, c_type), symbol in zip(arguments, symbols):
        if c_type is None:
            inputs.append(symbol)
            names.append(name)
            layout.append((name, None, []))
        else:
            inputs.extend(symbol.read.values())
            names.extend(f"{name}_{attribute}" for attribute in symbol.read)
            layout.append((name, c_type, list(symbol.read)))
    function = casadi.Function(f"eq_{entry.function.__name__}", inputs, [casadi.SX(r) for r in results], names,
                               list(entry.outputs))
    return function, layout


def _wrapper(entry: Generated, function, layout) -> str:
    name = entry.function.__name__
    parameters, pointers = [], []
    for argument, c_type, attributes in layout:
        if c_type is None:
            parameters.append(f"double {argument}")
            pointers.append(f"&{argument}")
        else:
            parameters.append(f"const {c_type} *{argument}")
            pointers.extend(f"&{argument}->{attribute}" for attribute in attributes)
    clashes = set(entry.outputs) & {argument for argument, _, _ in layout}
    if clashes:
        raise BuildError(f"{name}: an output has the name of an argument ({', '.join(sorted(clashes))})")
    single = len(entry.outputs) == 1  # returned; several outputs go through pointers
    if not single:
        parameters += [f"double *{output}" for output in entry.outputs]
    results = f"&{entry.outputs[0]}" if single else ", ".join(entry.outputs)
    work = f"double w[{max(function.sz_w(), 1)}]; long long int iw[{max(function.sz_iw(), 1)}];"
    module = inspect.getmodule(entry.function).__name__
    return (f"/* {module}.{name} -> ({', '.join(entry.outputs)}) */\n"
            f"static inline {'double' if single else 'void'} {name}({', '.join(parameters)})\n{{\n"
            + (f"    double {entry.outputs[0]};\n" if single else "")
            + f"    const double *arg[{len(pointers)}] = {{{', '.join(pointers)}}};\n"
            f"    double *res[{len(entry.outputs)}] = {{{results}}};\n"
            f"    {work}\n"
            f"    {function.name()}(arg, res, iw, w, 0);\n"
            + (f"    return {entry.outputs[0]};\n" if single else "") + "}\n")


def _banner() -> str:
    sources = sorted({inspect.getsourcefile(e.function) for e in GENERATED})
    listed = ", ".join(Path(s).relative_to(FMU_SRC.parent).as_posix() for s in sources)
    return (f"/* Generated by fmu_build/equations.py (CasADi {_casadi().__version__}) from {listed}:\n"
            " * do not edit; change the Python source and rebuild (python build_fmu.py). */\n")


def traced() -> list[tuple[Generated, object, list]]:
    """Each entry with its CasADi Function and its arguments: [(argument, C type or None, [attribute, ...])],
    in the order of the Function's inputs."""
    casadi = _casadi()
    return [(entry, *_trace(entry, casadi)) for entry in GENERATED]


@functools.lru_cache(maxsize=1)
def generate() -> dict[str, str]:
    """{file name: text} of the generated C source and header (traced once per process: the build
    needs them for the GUID and for sources/)."""
    casadi = _casadi()
    traced_entries = traced()
    generator = casadi.CodeGenerator(SOURCE_NAME, {"with_header": False, "with_export": False,
                                                   "casadi_real": "double", "casadi_int": "long long int",
                                                   "prefix": "eq_internal_"})
    for _, function, _ in traced_entries:
        generator.add(function)
    # CasADi's calling convention passes work arrays and a memory index these functions do not use
    # (math.h first: its functions must not be declared hidden)
    pragmas = ("#include <math.h>\n#if defined(__GNUC__)\n#pragma GCC diagnostic ignored \"-Wunused-parameter\"\n#endif\n"
               "#if defined(__GNUC__) && !defined(_WIN32)\n#pragma GCC visibility push(hidden)\n#endif\n")
    source = _banner() + pragmas + generator.dump()
    declarations = "".join(f"int {function.name()}(const double **arg, double **res, long long int *iw, double *w, "
                           "int mem);\n" for _, function, _ in traced_entries)
    wrappers = "\n".join(_wrapper(entry, function, layout) for entry, function, layout in traced_entries)
    header = (_banner() + "#ifndef ESTIMATOR_EQUATIONS_H\n#define ESTIMATOR_EQUATIONS_H\n\n"
              "/* the types of the object arguments (VehicleParameters, PayloadState) come before this header */\n"
              f'#include "{SOURCE_NAME}"\n\n' + declarations + "\n" + wrappers + "\n#endif\n")
    return {SOURCE_NAME: source, HEADER_NAME: header}


def write_equations(folder: Path) -> list[Path]:
    """Write the generated C source and header into `folder`; their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in generate().items():
        (folder / name).write_text(text)
        written.append(folder / name)
    return written
