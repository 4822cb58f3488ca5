"""The package's version, in a module of its own: the modules that put it in their cache keys
(``cache``, ``urdf_check``, ``maps``) and the CLI read it here, not from the package
``__init__`` (which sits above every module and re-exports them)."""

__version__ = "0.1.0"
