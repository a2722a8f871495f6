"""Symbolic model of the vibrissa: mechanics, normal form, signals and controller."""
from .plant import acceleration, rod_acceleration

__all__ = ["acceleration", "rod_acceleration"]
