"""The benchmark's protocol: what every row of every suite goes through.

:mod:`.method` (the method protocol and its env inverse), :mod:`.registry` (every method by
name: built in, plugins, ``module:attribute``), :mod:`.runner` (the one runner), :mod:`.suites`
(named, versioned task sets), :mod:`.results` (results files and :func:`~.results.evaluate`),
:mod:`.statistics` (the paired hierarchical bootstrap) and :mod:`.compare` (a result beside the
published rows, with paired tests)."""
