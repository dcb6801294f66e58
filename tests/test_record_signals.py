"""Record.from_signals (a record built from arrays: the MuJoCo loop, the Ray engine's records)
keeps the controller's sample time and output limit, so its metrics equal the original run's."""

import numpy as np

import tlsmc
from tlsmc import _tlsmc


def test_a_record_rebuilt_from_its_signals_has_the_same_metrics():
    sc = tlsmc.Scenario.from_toml_string(
        tlsmc.sim1().to_toml().replace("duration = 10.0", "duration = 1.0").replace("200.0", "4.0")
    )
    for c in ("Proposed", "PPPD"):
        result = sc.run(c)
        signals = {"t": result.t, **{n: getattr(result, n) for n in _tlsmc.SIGNALS if n != "t"}, **result.gains}
        rebuilt = tlsmc.Result(_tlsmc.Record.from_signals(sc.raw.controller(c), signals), sc.name)
        a, b = result.metrics((0.0, 1.0)), rebuilt.metrics((0.0, 1.0))
        assert a.saturation.max() > 0.1  # the 4 N·m limit is really hit
        for name in _tlsmc.METRIC_NAMES:
            np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=f"{c}: {name}")
