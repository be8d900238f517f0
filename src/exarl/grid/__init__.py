"""Batched phasor-domain transient simulation of power systems (IEEE 39-bus FIDVR case)."""
