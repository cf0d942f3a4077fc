"""Configuration: the scenario schema (:mod:`.schema`), validation (:mod:`.validation`),
loading TOML with ``extends`` and dotted overrides (:mod:`.scenario`), check expressions
(:mod:`.expressions`) and values as text (:mod:`.values`)."""
