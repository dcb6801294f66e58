"""Coverage-guided fuzzing (atheris / libFuzzer) of the scenario-file reader.

Any bytes may come in. The reader must answer with a Scenario or with a ScenarioError /
ParameterError (both ValueError) that names the file; anything else — another exception, a hang,
a crash, a scenario that asks for more samples than the cap — is a bug.

    python fuzz/python/fuzz_scenario_toml.py fuzz/corpus/scenario_toml -max_total_time=60
"""

from __future__ import annotations

import sys

import atheris

with atheris.instrument_imports():
    import tlsmc
    from tlsmc import ParameterError, ScenarioError
    from tlsmc.scenarios import Scenario

SOURCE = "<fuzz>"
MAX_SAMPLES = 100_000_000  # the core's cap on a run's length (tlsmc_core::sim::MAX_SAMPLES)


def one_input(data: bytes) -> None:
    text = data.decode("utf-8", errors="replace")
    try:
        sc = Scenario.from_toml_string(text, source=SOURCE)
    except (ScenarioError, ParameterError) as e:
        if SOURCE not in str(e):
            raise AssertionError(f"error does not name the file: {e}") from e
        return
    if not 0 < sc.samples <= MAX_SAMPLES:
        raise AssertionError(f"accepted a scenario with {sc.samples} samples")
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
