"""The native estimator's C, generated from the Python source (model-based design).

The estimator exists once, as the pure functions of `truck_contact_forces.estimator` over its flat
state (`EstimatorState`, laid out by `truck_contract.state_vector`). Each function listed in
`GENERATED` is traced through CasADi's symbolic `SX` type (the same Python code that runs on floats
in the Python FMU, operation by operation; a choice made at run time is `algebra.branch` or
`algebra.select`) and written out as C by `sx_c`, in which a choice computes only the side it takes;
the native FMU's sources get the result at build time:

- `estimator_equations_impl.h`: one function `eq_<name>(arg, res)` per entry (hidden from the FMU's
  exports);
- `estimator_state.h`: the length and the offset of each field of the states (`X_LENGTH`,
  `X_FORCES`, ...), for the driver and the FMI layer;
- `estimator_equations.h`: includes the implementation and gives a typed C wrapper per entry, named as the Python
  function, with its Python arguments in their order: a state (a NamedTuple) or a vector is a
  `const double *` to its flat values, the vehicle parameters and the settings are pointers to the C
  structs of the contract (`model_parameters.h`), whose fields are read by the names the Python code
  reads (a group's field, `settings.gains.K_r`, by its own name: the C struct is flat); one scalar result is returned, other results come back through pointers (a state into a
  `double *` array, which may be an argument's: results are written after the arguments are read), in
  the order the Python function returns them.

The driver (`estimator_core.c`) includes the header, so the equations are compiled in its
translation unit. Nothing here is committed: `python build_fmu.py` writes the files into the FMU's
`sources/` (and the tests into their build folders). Each operation is written as traced (no
reassociation, no contraction), so the C gives the Python's values bitwise on linux64, where both use
the same libm, signs of zero included. CasADi is needed at build time only; the generated C is plain C99.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import io
import inspect
import sys
import tokenize
import typing
from dataclasses import dataclass, field
from pathlib import Path

from . import FMU_SRC, BuildError
from .sx_c import function_c

if str(FMU_SRC) not in sys.path:  # the cores, when the project is not installed
    sys.path.insert(0, str(FMU_SRC))

from truck_contact_forces import estimator, fmu_state, settings as settings_module, springs, tuning  # noqa: E402
from truck_contract.signals import INPUT_NAMES  # noqa: E402
from truck_contract.state_vector import flatten, length, slots, unflatten  # noqa: E402
from truck_contract.vehicle import VehicleParameters  # noqa: E402

SOURCE_NAME, HEADER_NAME, LAYOUT_NAME = "estimator_equations_impl.h", "estimator_equations.h", "estimator_state.h"
OBJECT_TYPES = {"VehicleParameters": VehicleParameters, "ObserverSettings": settings_module.ObserverSettings}


@dataclass(frozen=True)
class Generated:
    """One Python function generated in C: `outputs` names its results; `vectors` gives the length of each
    argument that is a plain tuple of floats (a state argument's length comes from its NamedTuple type)."""

    function: object
    outputs: tuple[str, ...]
    vectors: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.function.__name__


GENERATED = (
    Generated(estimator.estimator_constants, ("c",)),
    Generated(estimator.estimator_start, ("x",)),
    Generated(estimator.same_sample_time, ("same",)),
    Generated(estimator.estimator_prepare, ("x_next", "sample"), {"u": len(INPUT_NAMES)}),
    Generated(estimator.estimator_substeps, ("count",)),
    Generated(estimator.estimator_substep, ("x_next",)),
    Generated(estimator.estimator_finish, ("x_next",)),
    Generated(settings_module.super_twisting_gains, ("alpha", "lambda_")),
    Generated(settings_module.levant_bound, ("bound",)),
    Generated(springs.static_roll_damping_ratio, ("zeta",)),
)

# The states whose layout the C sees: (macro prefix, NamedTuple default instance)
LAYOUTS = (("X", estimator.EstimatorState()), ("SAMPLE", estimator.Sample()), ("C", estimator.EstimatorConstants()))


class _Attributes:
    """An object argument while tracing: each field the code reads becomes a symbol; a property of its
    Python class is evaluated on those symbols; a group of fields (a dataclass field of the class, as the
    settings' `gains`) is an `_Attributes` of its own whose fields share `read`, so that the C reads each
    from the flat struct under its own name (the names are unique across the groups)."""

    def __init__(self, name: str, casadi, python_class, read: dict | None = None):
        self._name, self._casadi, self._class = name, casadi, python_class
        self.read = {} if read is None else read

    def __getattr__(self, attribute: str):
        if attribute.startswith("_"):
            raise AttributeError(attribute)
        computed = getattr(self._class, attribute, None)
        if isinstance(computed, property):
            return computed.fget(self)
        if isinstance(computed, functools.cached_property):
            return computed.func(self)
        group = getattr(self._class, "__dataclass_fields__", {}).get(attribute)
        if group is not None and dataclasses.is_dataclass(group.default_factory):
            return _Attributes(self._name, self._casadi, group.default_factory, self.read)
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
        casadi.GlobalOptions.setNumpyMode(-1)  # numpy's functions of a symbol give symbols, quietly
    except AttributeError:
        pass
    # each operation as written: on the fly CasADi would simplify x + (y - x) to y, and x * 0 to 0, which
    # floats do not (round-off, inf, NaN)
    casadi.GlobalOptions.setSimplificationOnTheFly(False)
    return casadi


@dataclass
class Argument:
    """One argument of a generated function: `kind` is "scalar", "vector" (`length` values, a state when
    `template` is its default instance) or "object" (`c_type`, the fields read in `attributes`)."""

    name: str
    kind: str
    length: int = 1
    template: object = None
    c_type: str = ""
    attributes: list = field(default_factory=list)


def _arguments(entry: Generated, casadi):
    hints = typing.get_type_hints(entry.function)
    arguments, values = [], []
    for name in inspect.signature(entry.function).parameters:
        hint = hints.get(name)
        if isinstance(hint, type) and hint.__name__ in OBJECT_TYPES:
            argument = Argument(name, "object", c_type=hint.__name__)
            value = _Attributes(name, casadi, OBJECT_TYPES[hint.__name__])
            argument.attributes = value.read
        elif isinstance(hint, type) and issubclass(hint, tuple) and hasattr(hint, "_fields"):
            template = hint()
            argument = Argument(name, "vector", length(template), template)
            symbol = casadi.SX.sym(name, argument.length)
            value = unflatten(template, [symbol[i] for i in range(argument.length)])
        elif name in entry.vectors:
            argument = Argument(name, "vector", entry.vectors[name])
            symbol = casadi.SX.sym(name, argument.length)
            value = tuple(symbol[i] for i in range(argument.length))
        else:
            argument = Argument(name, "scalar")
            value = casadi.SX.sym(name)
        argument.symbol = symbol if argument.kind == "vector" else value
        arguments.append(argument)
        values.append(value)
    return arguments, values


def _trace(entry: Generated, casadi):
    """(CasADi Function, [Argument], [output lengths]) of one entry."""
    arguments, values = _arguments(entry, casadi)
    results = entry.function(*values)
    results = results if len(entry.outputs) > 1 else (results,)
    if len(results) != len(entry.outputs):
        raise BuildError(f"{entry.function.__name__} returns {len(results)} values, {len(entry.outputs)} named")
    outputs = [casadi.vertcat(*[casadi.SX(v) for v in flatten(r)]) for r in results]
    inputs, names = [], []
    for argument in arguments:
        if argument.kind == "object":
            inputs.extend(argument.attributes.values())
            names.extend(f"{argument.name}_{a}" for a in argument.attributes)
        else:
            inputs.append(argument.symbol)
            names.append(argument.name)
    function = casadi.Function(f"eq_{entry.name}", inputs, outputs, names, list(entry.outputs))
    return function, arguments, [o.numel() for o in outputs]


def _wrapper(entry: Generated, function, arguments, sizes) -> str:
    name = entry.name
    parameters, pointers, locals_ = [], [], []
    for argument in arguments:
        if argument.kind == "scalar":
            parameters.append(f"double {argument.name}")
            pointers.append(f"&{argument.name}")
        elif argument.kind == "vector":
            parameters.append(f"const double *{argument.name}")
            pointers.append(argument.name)
        else:
            parameters.append(f"const {argument.c_type} *{argument.name}")
            if not argument.attributes:  # a function that reads none of its fields
                locals_.append(f"    (void){argument.name};\n")
            for attribute in argument.attributes:  # int fields (choices, switches) too: copied as doubles
                local = f"{argument.name}_{attribute}"
                locals_.append(f"    const double {local} = (double){argument.name}->{attribute};\n")
                pointers.append(f"&{local}")
    clashes = set(entry.outputs) & {a.name for a in arguments}
    if clashes:
        raise BuildError(f"{name}: an output has the name of an argument ({', '.join(sorted(clashes))})")
    single = len(entry.outputs) == 1 and sizes[0] == 1  # returned
    if not single:
        parameters += [f"double *{output}" for output in entry.outputs]
    results = f"&{entry.outputs[0]}" if single else ", ".join(entry.outputs)
    module = inspect.getmodule(entry.function).__name__
    shapes = ", ".join(f"{o}[{n}]" if n > 1 else o for o, n in zip(entry.outputs, sizes))
    return (f"/* {module}.{name} -> ({shapes}) */\n"
            f"static inline {'double' if single else 'void'} {name}({', '.join(parameters)})\n{{\n"
            + "".join(locals_)
            + (f"    double {entry.outputs[0]};\n" if single else "")
            + f"    const double *arg[{max(len(pointers), 1)}] = {{{', '.join(pointers) or '0'}}};\n"
            f"    double *res[{len(entry.outputs)}] = {{{results}}};\n"
            f"    {function.name()}(arg, res);\n"
            + (f"    return {entry.outputs[0]};\n" if single else "") + "}\n")


def _macro(slot_name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in slot_name).upper().strip("_").replace("__", "_")


def tuning_defines() -> list[str]:
    """`#define TUNING_<NAME> <value>  /* its comment */` of each constant of `truck_contact_forces.tuning`, exactly
    (a tuple as a C initialiser): the generated equations use the values as literals, the defines show them."""
    source = inspect.getsource(tuning)
    comments = {token.start[0]: token.string.lstrip("# ") for token in
                tokenize.generate_tokens(io.StringIO(source).readline) if token.type == tokenize.COMMENT}
    lines = ["/* the estimator's tuning constants (truck_contact_forces/tuning.py; docs/method.md section 6.5) */"]
    for node in ast.parse(source).body:
        if isinstance(node, ast.Assign):
            name = node.targets[0].id
            value = getattr(tuning, name)
            text = "{" + ", ".join(map(repr, value)) + "}" if isinstance(value, tuple) else repr(value)
            lines.append(f"#define TUNING_{name} {text}  /* {comments[node.end_lineno].replace('*/', '* /')} */")
    return lines


def layout_macros() -> list[str]:
    """`#define`s of each state's length and of the offset of each of its fields (the first entry of a tuple)."""
    lines = []
    for prefix, template in LAYOUTS:
        lines.append(f"#define {prefix}_LENGTH {length(template)}")
        seen = set()
        for offset, (slot, unit) in enumerate(slots(template, prefix)):
            base = slot[:slot.rfind("[")] if slot.endswith("]") else slot
            macro = _macro(base)
            if macro not in seen:
                seen.add(macro)
                lines.append(f"#define {macro} {offset}  /* {slot} [{unit or '-'}] */")
    state = fmu_state.LAYOUT
    lines += ["/* the FMUs' saved state as bytes (truck_contact_forces/fmu_state.py) */",
              f'#define FMU_STATE_MAGIC "{state.magic.decode()}"',
              f"#define FMU_STATE_VERSION {state.version}u",
              f"#define FMU_STATE_VALUE_COUNT {state.value_count}",
              f"#define FMU_STATE_LAYOUT_HASH 0x{state.layout_hash:016x}ull"]
    return lines + tuning_defines()


def _banner() -> str:
    sources = sorted({inspect.getsourcefile(m) for m in (estimator, settings_module, springs)})
    listed = ", ".join(Path(s).relative_to(FMU_SRC.parent).as_posix() for s in sources)
    return (f"/* Generated by fmu_build/equations.py (CasADi {_casadi().__version__}) from {listed} and the modules\n"
            " * they import: do not edit; change the Python source and rebuild (python build_fmu.py). */\n")


@functools.lru_cache(maxsize=1)
def traced() -> list:
    """Each entry with its CasADi Function, its arguments and its outputs' lengths (traced once per process)."""
    casadi = _casadi()
    return [(entry, *_trace(entry, casadi)) for entry in GENERATED]


@functools.lru_cache(maxsize=1)
def generate() -> dict[str, str]:
    """{file name: text} of the generated C source and header (generated once per process: the build
    needs them for the GUID and for sources/)."""
    casadi = _casadi()
    traced_entries = traced()
    # math.h first: its functions must not be declared hidden; a variable set in one branch and read in
    # another under the same condition is not one the compiler can prove set
    pragmas = ("#include <math.h>\n#if defined(__GNUC__)\n#pragma GCC diagnostic ignored \"-Wmaybe-uninitialized\"\n"
               "#pragma GCC diagnostic ignored \"-Wuninitialized\"\n"
               "#endif\n#if defined(__GNUC__) && !defined(_WIN32)\n#pragma GCC visibility push(hidden)\n#endif\n")
    source = _banner() + pragmas + "\n".join(function_c(function, casadi, function.name())
                                               for _, function, _, _ in traced_entries)
    wrappers = "\n".join(_wrapper(entry, function, arguments, sizes)
                         for entry, function, arguments, sizes in traced_entries)
    header = (_banner() + "#ifndef ESTIMATOR_EQUATIONS_H\n#define ESTIMATOR_EQUATIONS_H\n\n"
              "/* the types of the object arguments (VehicleParameters, ObserverSettings) come before this header;\n"
              " * one translation unit includes it (the driver) */\n"
              f'#include "{LAYOUT_NAME}"\n#include "{SOURCE_NAME}"\n\n' + wrappers
              + "\n#endif\n")
    layout = (_banner() + "#ifndef ESTIMATOR_STATE_H\n#define ESTIMATOR_STATE_H\n\n" + "\n".join(layout_macros())
              + "\n\n#endif\n")
    return {SOURCE_NAME: source, HEADER_NAME: header, LAYOUT_NAME: layout}


def write_equations(folder: Path) -> list[Path]:
    """Write the generated C source and header into `folder`; their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in generate().items():
        (folder / name).write_text(text)
        written.append(folder / name)
    return written
