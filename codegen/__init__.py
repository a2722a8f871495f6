"""Code generation: the symbolic closed loop of :mod:`vibrissa.model` written as C."""
