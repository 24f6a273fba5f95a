"""r3lib: the Manutec r3 robot and the optimal control methods of von Stryk and Schlemmer (1993)."""
from .model import Robot

__all__ = ["Robot"]
