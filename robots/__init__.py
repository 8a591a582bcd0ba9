"""Nominal robot models shipped with calibrate (DH tables as TOML), installed as ``calibrate.robots``."""
