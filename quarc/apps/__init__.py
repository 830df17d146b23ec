"""The applications at the top of the layers: the ``quarc`` command (:mod:`quarc.apps.cli` and
one ``*_commands`` module per group of subcommands), the benchmarks (``bench_*``), the demo,
scene rendering, the model trial, and the web app
(:mod:`quarc.apps.web`). Nothing below imports from here; :mod:`quarc.gym` sits at the same level."""
