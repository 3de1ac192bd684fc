"""Physical constants, each written once for the whole project (docs/method.md section 3.2)."""

GRAVITY = 9.81  # m/s2, standard gravity as the paper's axle model uses it
