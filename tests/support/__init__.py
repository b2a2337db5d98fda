"""Code the tests share: small test games and the registry isolation their registrations need.

``tests/`` is on ``sys.path`` while the suite runs (pytest's default ``prepend`` import mode puts the folder of
``tests/conftest.py`` there), so a test imports these as ``support.tiny_game`` and ``support.registry_tables``.
"""
