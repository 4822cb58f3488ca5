"""Reference models for the tests. The dynamics oracles (``planar_lagrangian``, ``puma_dh``,
``pendulum_chain``) are written without Pinocchio or dlcc_pin; ``closed_loop`` is not: it is the
plain loop built on dlcc_pin's own ``ReducedModel.terms_from`` (Pinocchio's CRBA and RNEA) and
its controllers, independent of the fast simulator only; ``paper_paths`` re-exports
:mod:`dlcc_pin.paper_paths` next to its own study tools.

- :mod:`tests.reference.planar_lagrangian`: a sympy Lagrangian of the planar mobile manipulator
  (paper Table 1, Eq. 34-38) in the paper's coordinates q = [x_f, y_f, theta0, theta1, theta2].
- :mod:`tests.reference.closed_loop`: the plain closed loop (numpy at every Runge-Kutta stage,
  nothing cached) that the fast simulator is checked against.
- :mod:`tests.reference.puma_dh`: the standard DH product formula of the three-joint Puma on a
  linear track (paper Table 2), its mass matrix from geometric Jacobians, and a hand-derived
  gravity torque formula.
- :mod:`tests.reference.pendulum_chain`: a chain of coupled inverted pendulums of any even state
  dimension, the nonlinear reference system of the GHJB tests and of ``bench/ghjb.py``.
- :mod:`tests.reference.small_urdf`, :mod:`tests.reference.user_scenarios`: URDF and scenario
  texts written by hand, as a user would, shared by several test files.

They share the numbers of the URDFs in ``robots/`` but none of their code; see
``robots/README.md`` for the modelling choices both sides follow.
"""
