"""springmesh: elastic sheets, cloth and pads as mass-spring-damper networks.

    scene = springmesh.load_scene("paper-cube-sj")      # a preset name or a TOML path
    model = springmesh.build(scene)
    result = springmesh.simulator(model).run()
    print(springmesh.metrics.summary(model, result.state))
"""

from . import metrics, topology
from .build import build
from .errors import SceneError, SimulationError, SpringmeshError
from .experiments.fit import fit
from .links import LinkLaw
from .model import Model
from .scene import Scene, list_presets, load_scene, scene_from_dict
from .simulation import RunResult, Simulator, simulator
from .state import State

__version__ = "0.1.0"

__all__ = [
    "LinkLaw", "Model", "RunResult", "Scene", "SceneError", "SimulationError", "Simulator", "SpringmeshError",
    "State", "build", "fit", "list_presets", "load_scene", "metrics", "scene_from_dict", "simulator", "topology",
]
