"""Coverage-guided fuzzing (atheris / libFuzzer) of the scenario-file reader.

Any bytes may come in. The reader must answer with a Scenario or with a ScenarioError /
ParameterError (both ValueError) that names the file on one line; anything else — another
exception, a hang, a crash, a scenario that asks for more samples or substeps than the caps, a
name that is not a safe file-name stem (issue 12: it names `tlsmc run`'s output files), a
parameter outside the core's envelope — is a bug.

    python fuzz/python/fuzz_scenario_toml.py fuzz/corpus/scenario_toml -max_total_time=60
"""

from __future__ import annotations

import math
import sys

import atheris
import numpy as np

with atheris.instrument_imports():
    import tlsmc
    from tlsmc import ParameterError, ScenarioError
    from tlsmc.scenario_file.rules import MAX_SUBSTEPS, name_problem
    from tlsmc.scenarios import Scenario

SOURCE = "<fuzz>"
MAX_SAMPLES = 10_000_000  # the reader's cap on a run's length (tlsmc.scenario_file.rules.MAX_SAMPLES)
PARAM_MAX = 1e12  # the core's parameter envelope (tlsmc_core::error::PARAM_MAX)


def check_envelope(sc: Scenario) -> None:
    """Every number a loaded scenario holds is finite and inside the core's envelope."""
    d = sc.to_dict()
    values = [*d["plant"].values(), *d["loop"].values(), *d["initial"].values(), *d["reference"].values()]
    for table in d["controller"].values():
        values += table.values()
    for v in values:
        for x in np.ravel(np.asarray(v, dtype=object)):
            if isinstance(x, str):
                continue
            if not (math.isfinite(float(x)) and abs(float(x)) <= PARAM_MAX):
                raise AssertionError(f"accepted a parameter outside the envelope: {x!r} in {d}")


def one_input(data: bytes) -> None:
    text = data.decode("utf-8", errors="replace")
    try:
        sc = Scenario.from_toml_string(text, source=SOURCE)
    except (ScenarioError, ParameterError) as e:
        if SOURCE not in str(e) or "\n" in str(e):
            raise AssertionError(f"error does not name the file on one line: {e!r}") from e
        return
    if not 0 < sc.samples <= MAX_SAMPLES:
        raise AssertionError(f"accepted a scenario with {sc.samples} samples")
    if not 1 <= sc.raw.substeps <= MAX_SUBSTEPS:
        raise AssertionError(f"accepted a scenario with {sc.raw.substeps} substeps")
    if name_problem(sc.name) is not None:
        raise AssertionError(f"accepted an unsafe scenario name {sc.name!r}")
    check_envelope(sc)
    # A scenario that loads must also survive its own round trip.
    again = Scenario.from_toml_string(sc.to_toml(), source=SOURCE)
    if again.to_toml() != sc.to_toml():
        raise AssertionError("TOML round trip changed the scenario")


def main() -> None:
    assert tlsmc.__version__
    atheris.Setup(sys.argv, one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
