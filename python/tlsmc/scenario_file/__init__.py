"""Scenario files: :mod:`~tlsmc.scenario_file.read` (text to the parts of a :class:`tlsmc.Scenario`),
:mod:`~tlsmc.scenario_file.write` (the annotated export), the ``[montecarlo]`` table
(:mod:`~tlsmc.scenario_file.montecarlo_table`) and the limits and checks they share
(:mod:`~tlsmc.scenario_file.rules`). The format: docs/scenario-file.md."""
