"""vibrissa: an animal whisker as a mechanical system under adaptive lambda-tracking."""
__version__ = "0.1.0"
