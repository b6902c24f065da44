"""Ray-traced FMCW radar (work in progress: see docs/radar.md)."""
