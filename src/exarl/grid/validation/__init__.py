"""Validation helpers: reference runs of established simulators (ANDES)."""
