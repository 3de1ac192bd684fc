"""The contract both cores share: what an estimator input, a vehicle and an FMU variable are.

Imported by the estimator core (`truck_contact_forces`), the reference plant (`truck_plant`),
the FMU wrappers, the build and the harness; it imports none of them. Modules:

- `signals`: the signal table (names, units, meanings, plausibility limits) and the status bits;
- `vehicle`: the vehicle parameter sets (`vehicles/*.toml`) and their loader;
- `vehicle_model`: the forward equations of docs/method.md section 3;
- `codes`: the integer codes of the FMU parameters as enums;
- `parameter_fields`: parameters declared with unit, meaning and range, and their check;
- `fmi`: the FMU variable record, units and display units;
- `state_vector`: a state of named tuples of floats as one vector, each entry named with its unit;
- `state_bytes`: an FMU's saved state as bytes (header, float64 values, checksum);
- `constants`: gravity.
"""

__version__ = "0.1.0"
