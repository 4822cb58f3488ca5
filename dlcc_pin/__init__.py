"""dlcc_pin: dynamic load carrying capacity of mobile manipulators, on Pinocchio."""

__version__ = "0.1.0"
