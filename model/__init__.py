"""Symbolic model of the vibrissa: mechanics, normal form, signals and controller."""
