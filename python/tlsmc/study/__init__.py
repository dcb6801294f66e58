"""The study tools: many runs as one table (:mod:`~tlsmc.study.batch`, with the local and Ray
engines :mod:`~tlsmc.study.local` and :mod:`~tlsmc.study.engine_ray`), Monte Carlo robustness
(:mod:`~tlsmc.study.montecarlo`) and equal-effort tuning (:mod:`~tlsmc.study.tune`).
``tlsmc.run_batch`` and ``tlsmc.BatchResult`` are re-exported from :mod:`tlsmc`."""
