"""flexirob_core — everything of flexirob that is not web.

One module per idea of the specification: the robot model (:mod:`robot_model`), the
physics plant (:mod:`plant`), torque-level control modes (:mod:`control_modes`), the collision
monitor (:mod:`collision`), scenes (:mod:`scene`), learners (:mod:`learner`,
:mod:`reservoir`, :mod:`esn_ridge`), the training worker (:mod:`training_worker`), and,
built on those, the interaction controller, sessions, the virtual tutor, the hierarchical
controller and the evaluation. Units throughout: metres, radians, seconds, newtons.
"""

__version__ = "0.1.0"
