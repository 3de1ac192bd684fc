"""Validation campaigns: many co-simulations of the plant and estimator FMUs on a Dask cluster.

`python -m harness campaign FILE.toml` reads a campaign file (`spec`: the axes, the variants of
deliberate errors, their product or a listed subset; every name checked before anything runs),
runs each co-simulation as a Dask task in a worker process (`execute`), keeps each finished run
as one Parquet part file and merges them into one table (`results`), and writes `summary.md`
with the sensitivities and plots (`summary`). `progress` is the progress line on stderr.
"""

from .spec import CampaignError, load_campaign

__all__ = ["CampaignError", "load_campaign"]
