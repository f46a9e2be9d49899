"""Effect blocks, one module each; the registry is :mod:`stewart_emulator.core.registry`."""
