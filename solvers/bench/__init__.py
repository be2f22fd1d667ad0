"""The benchmarks' library: reference solvers and measurement grids for ``scripts/bench_*.py``,
``scripts/quality.py`` and the tests. Not shipped in the extension (``blender_manifest.toml`` leaves out
``/solvers/bench/``), so no shipped module imports it (``tests/solvers/test_import_graph.py``)."""
