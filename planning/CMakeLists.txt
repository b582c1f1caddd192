# planning: no sources yet (see docs/architecture.md for what lands here).
