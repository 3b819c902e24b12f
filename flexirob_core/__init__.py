"""flexirob_core — everything of flexirob that is not web: a library in layers.

``robot``        the LWR model (pinocchio), the backend interface and the pybullet plant, control modes, collisions
``cell``         the work cell (robot + scene + interaction handles), posture constraints, scene files
``teaching``     the interaction controller (Fig. 2 state machine), the recorder, events, the virtual tutor
``learning``     the learners (reservoir BPDC + IP, ESN ridge, ISSGPR, LWPR, XCSF), data sets, model files, worker
``execution``    the hierarchical controller, paths and drawing planes, the executor
``evaluation``   the Table II protocol, the headless pipeline, figures
``persistence``  sessions, the crash journal, atomic writes
``study``        the iCub study on the simulated LWR

Each layer imports only the ones above it in this list (``study`` uses ``robot`` and ``learning``).
The stable API is re-exported here; importing it is lazy. Units throughout: metres, radians,
seconds, newtons.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from flexirob_core._lazy import lazy_exports

if TYPE_CHECKING:
    from .cell import Scene, WorkCell, list_scenes, load_scene, parse_scene, scene_path
    from .errors import FlexirobError
    from .execution import DrawingPlane, Executor, HierarchicalController, Path
    from .learning import (
        Learner,
        OnlineLearner,
        TrainingWorker,
        learner_class,
        learner_names,
        load_dataset,
        load_model,
        save_model,
    )
    from .persistence import Session, load_session, save_session
    from .robot import CollisionMonitor, JointState, PybulletPlant, RobotBackend, RobotModel, RobotSpec
    from .teaching import InteractionController, Mode, Recorder, VirtualTutor

__version__ = "0.3.0"

_EXPORTS: dict[str, str] = {
    "RobotModel": ".robot",
    "RobotSpec": ".robot",
    "RobotBackend": ".robot",
    "JointState": ".robot",
    "PybulletPlant": ".robot",
    "CollisionMonitor": ".robot",
    "WorkCell": ".cell",
    "Scene": ".cell",
    "load_scene": ".cell",
    "parse_scene": ".cell",
    "scene_path": ".cell",
    "list_scenes": ".cell",
    "InteractionController": ".teaching",
    "Mode": ".teaching",
    "Recorder": ".teaching",
    "VirtualTutor": ".teaching",
    "Learner": ".learning",
    "OnlineLearner": ".learning",
    "learner_class": ".learning",
    "learner_names": ".learning",
    "TrainingWorker": ".learning",
    "save_model": ".learning",
    "load_model": ".learning",
    "load_dataset": ".learning",
    "HierarchicalController": ".execution",
    "Path": ".execution",
    "DrawingPlane": ".execution",
    "Executor": ".execution",
    "Session": ".persistence",
    "save_session": ".persistence",
    "load_session": ".persistence",
    "FlexirobError": ".errors",
}
__all__ = [
    "CollisionMonitor",
    "DrawingPlane",
    "Executor",
    "FlexirobError",
    "HierarchicalController",
    "InteractionController",
    "JointState",
    "Learner",
    "Mode",
    "OnlineLearner",
    "Path",
    "PybulletPlant",
    "Recorder",
    "RobotBackend",
    "RobotModel",
    "RobotSpec",
    "Scene",
    "Session",
    "TrainingWorker",
    "VirtualTutor",
    "WorkCell",
    "__version__",
    "learner_class",
    "learner_names",
    "list_scenes",
    "load_dataset",
    "load_model",
    "load_scene",
    "load_session",
    "parse_scene",
    "save_model",
    "save_session",
    "scene_path",
]


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
