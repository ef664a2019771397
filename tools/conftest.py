"""pytest configuration of the Python tests: they import the installed packages ``partdex_ref``
and ``partdex_tools`` (``pip install -e tools``, done by ``tools/setup.sh``), nothing else."""

try:
    import partdex_ref  # noqa: F401
    import partdex_tools  # noqa: F401
except ImportError as e:  # pragma: no cover - a setup problem, not a test failure
    raise ImportError("partdex_ref/partdex_tools are not installed: run `bash tools/setup.sh` "
                      "(it runs `pip install -e tools` into tools/.venv)") from e
