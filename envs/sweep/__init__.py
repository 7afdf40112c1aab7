"""Sweeps: many runs from a spec, a result store that survives interruption, backends.

- :mod:`envs.sweep.spec`: seed lists, TOML/JSON specs, the built-in ``suite``, the plan;
- :mod:`envs.sweep.store`: run keys and one atomic JSON record per run;
- :mod:`envs.sweep.claims`: claim files, so several drivers can share one store;
- :mod:`envs.sweep.backends`: the ``local`` process pool and ``ray``, one interface;
- :mod:`envs.sweep.runner`: skip stored runs, run the rest, record each as it finishes;
- :mod:`envs.sweep.summary`: the summary table from the store.
"""
